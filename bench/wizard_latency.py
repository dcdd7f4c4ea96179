"""Wizard latency: from the wizard's decision request to the robot's long-poll returning it.

Against a real server (SQLite): the robot parks in `next-action?wait=10`, the wizard posts
the decision, and the time until the robot holds the act is measured (one process, two
threads, one clock). The baseline in the same run is what peer WoZ tools do: the robot
polls once a second. Prints the baseline, the ratio, and last the median in ms.

    .venv/bin/python bench/wizard_latency.py [--rounds 60]
"""

from __future__ import annotations

import argparse
import statistics
import sys
import tempfile
import threading
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path[:0] = [str(ROOT), str(ROOT / "backend")]

POLL_INTERVAL_SECONDS = 1.0  # peer WoZ tools poll once a second


def long_poll_round(robot: object, wizard: object, robot_name: str) -> float:
    from ozmimic.client import RobotClient, WizardClient

    assert isinstance(robot, RobotClient) and isinstance(wizard, WizardClient)
    dialog = robot.open_dialog(robot_name)
    returned: list[float] = []
    parked = threading.Event()

    def poll() -> None:
        parked.set()
        action = robot.next_action(dialog.id, wait=10)
        returned.append(time.perf_counter())
        assert action is not None and action.action == "present"

    poller = threading.Thread(target=poll)
    poller.start()
    parked.wait()
    time.sleep(0.05)  # let the request reach the server and park
    sent = time.perf_counter()
    wizard.decide(dialog.id, 1, "present")
    poller.join()
    robot.end(dialog.id, "bench")
    return (returned[0] - sent) * 1000


def polling_round(robot: object, wizard: object, robot_name: str, phase: float) -> float:
    from ozmimic.client import RobotClient, WizardClient

    assert isinstance(robot, RobotClient) and isinstance(wizard, WizardClient)
    dialog = robot.open_dialog(robot_name)
    seen: list[float] = []
    started = threading.Event()

    def poll() -> None:
        started.set()
        while robot.next_action(dialog.id, wait=0) is None:
            time.sleep(POLL_INTERVAL_SECONDS)
        seen.append(time.perf_counter())

    poller = threading.Thread(target=poll)
    poller.start()
    started.wait()
    time.sleep(phase)  # the decision falls anywhere within the polling interval
    sent = time.perf_counter()
    wizard.decide(dialog.id, 1, "present")
    poller.join()
    robot.end(dialog.id, "bench")
    return (seen[0] - sent) * 1000


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rounds", type=int, default=60)
    parser.add_argument("--baseline-rounds", type=int, default=8)
    args = parser.parse_args()

    from tests.fixtures.database import sqlite_database
    from tests.fixtures.live_server import LiveServer
    from tests.fixtures.seeding import seed_accounts

    from ozmimic.client import RobotClient, WizardClient

    with tempfile.TemporaryDirectory() as tmp, sqlite_database(Path(tmp)) as url:
        credentials = seed_accounts(url)
        server = LiveServer(url, credentials, Path(tmp) / "server.log")
        server.start()
        try:
            robot = RobotClient(server.url, credentials.robot_token)
            wizard = WizardClient(server.url, credentials.wizard_token)
            for _ in range(3):  # warm-up
                long_poll_round(robot, wizard, credentials.robot_name)
            latencies = [
                long_poll_round(robot, wizard, credentials.robot_name) for _ in range(args.rounds)
            ]
            baseline = [
                polling_round(
                    robot,
                    wizard,
                    credentials.robot_name,
                    POLL_INTERVAL_SECONDS * (i + 0.5) / args.baseline_rounds,
                )
                for i in range(args.baseline_rounds)
            ]
        finally:
            server.stop()
    median = statistics.median(latencies)
    p90 = sorted(latencies)[int(0.9 * len(latencies))]
    print(f"long-poll: {args.rounds} rounds, p90 {p90:.1f} ms")
    print(f"baseline (poll once a second): median {statistics.median(baseline):.1f} ms")
    print(f"speed-up over 1 s polling: {statistics.median(baseline) / median:.0f}x")
    print(f"median decision → robot latency: {median:.1f} ms")


if __name__ == "__main__":
    main()
