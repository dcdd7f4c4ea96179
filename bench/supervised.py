"""Supervised autonomy, nobody watching: how close to its deadline each proposal reaches the robot.

Against a real server (SQLite) with a learned policy (recorded demonstrations, one retrain
through the API): 16 robots run supervised dialogs and nobody decides or holds. Each
robot reads the proposal's deadline (`pending.deadline` of the answer to its observation,
or to opening the dialog), parks in
`next-action?wait=…`, and notes when the act arrives; the offset is arrival − deadline
(one machine, one wall clock). An SSE listener counts the `decision` events per turn: each
proposal is committed once. The baseline in the same run is the wizard path: a wizard's
decision → the robot's long-poll returning it. Prints the baseline, the counts, and last
the p99 offset (goal: within 50 ms, none early, none twice).

    .venv/bin/python bench/supervised.py [--robots 16] [--turns 8] [--countdown 1.0] [--in-process]

Each robot runs in a process of its own, as robots on their own machines would; with
``--in-process`` they are threads of this one, and their shared GIL adds to the offsets.
"""

from __future__ import annotations

import argparse
import json
import multiprocessing
import statistics
import sys
import tempfile
import threading
import time
from collections import Counter
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
sys.path[:0] = [str(ROOT), str(ROOT / "backend")]

REPLIES = {"offer_more": "affirm", "offer_questions": "ask_on-topic", "present": "silence"}


def train(server: Any) -> None:
    import httpx
    from tests.integration.retrain_helpers import record_dialogs, simulated_dialogs

    record_dialogs(server.database_url, simulated_dialogs(12, seed=3))
    admin = {"Authorization": f"Bearer {server.admin_token}"}
    with httpx.Client(base_url=server.url, headers=admin, timeout=600) as http:
        response = http.post("/api/v1/models/retrain", json={"activate": True})
        response.raise_for_status()
        version = response.json()["version"]
        if not version["active"]:
            http.post(f"/api/v1/models/{version['id']}/activate").raise_for_status()


def listen(url: str, token: str, seen: list[dict[str, Any]], stop: threading.Event) -> None:
    import httpx

    headers = {"Authorization": f"Bearer {token}"}
    with (
        httpx.Client(base_url=url, headers=headers, timeout=None) as http,
        http.stream("GET", "/api/v1/events") as stream,
    ):
        for line in stream.iter_lines():
            if line.startswith("data:"):
                seen.append(json.loads(line[5:]))
            if stop.is_set():
                return


@dataclass
class RobotResult:
    offsets: list[float]  # ms, arrival − deadline
    received: Counter[tuple[int, int]]  # (dialog, turn) → acts received
    waiting_for: Counter[str]
    errors: list[str]


def warm_up() -> None:
    """Wait (in a pool process) until every robot process has started and imported the
    client: their start-up is the bench's CPU, not the server's, and would otherwise land
    on the first deadlines."""
    import ozmimic.client  # noqa: F401

    READY.wait()


def _share_barrier(barrier: Any) -> None:
    global READY
    READY = barrier


READY: Any = None


def run_robot(url: str, token: str, name: str, turns: int) -> RobotResult:
    """One robot in a process of its own (real robots share no interpreter, so no GIL)."""
    robot = SupervisedRobot(url, token, name, turns)
    robot.run()
    return robot.result()


class SupervisedRobot:
    """Runs supervised dialogs for `turns` turns; nobody decides anything."""

    def __init__(self, url: str, token: str, name: str, turns: int) -> None:
        from ozmimic.client import RobotClient

        self.client = RobotClient(url, token)
        self.name, self.turns = name, turns
        self.offsets: list[float] = []  # ms, arrival − deadline
        self.received: Counter[tuple[int, int]] = Counter()
        self.waiting_for: Counter[str] = Counter()
        self.errors: list[str] = []

    def result(self) -> RobotResult:
        return RobotResult(self.offsets, self.received, self.waiting_for, self.errors)

    def run(self) -> None:
        try:
            self._run()
        except Exception as error:  # reported, not raised in the thread
            self.errors.append(repr(error))

    def _run(self) -> None:
        client, done = self.client, 0
        dialog = client.open_dialog(self.name, "supervised")
        pending, turn = dialog.pending, 1
        while done < self.turns:
            if pending is None or pending.deadline is None:
                # A "confirm" act (say, end) waits for a wizard: nobody watches, so the
                # robot ends the dialog itself and starts another.
                self.waiting_for[pending.waiting_for if pending else "none"] += 1
                client.end(dialog.id, "bench")
                dialog = client.open_dialog(self.name, "supervised")
                pending, turn = dialog.pending, 1
                continue
            deadline = pending.deadline.timestamp()
            action = client.next_action(dialog.id, wait=max(0.0, deadline - time.time()) + 5)
            arrived = time.time()
            if action is None:
                self.errors.append(f"dialog {dialog.id} turn {turn}: no act 5 s after deadline")
                return
            self.offsets.append((arrived - deadline) * 1000)
            self.received[(dialog.id, turn)] += 1
            self.waiting_for["deadline"] += 1
            done += 1
            reply = REPLIES.get(action.action, "silence")
            observed = client.observe(dialog.id, turn, user_act=reply, attention=True)
            if observed.done:
                dialog = client.open_dialog(self.name, "supervised")
                pending, turn = dialog.pending, 1
                continue
            turn = observed.next_turn or turn + 1
            pending = observed.pending
        client.end(dialog.id, "bench")


def wizard_round(robot: Any, wizard: Any, name: str) -> float:
    """A wizard dialog: the decision → the robot's parked long-poll (ms)."""
    dialog = robot.open_dialog(name)
    returned: list[float] = []
    parked = threading.Event()

    def poll() -> None:
        parked.set()
        robot.next_action(dialog.id, wait=10)
        returned.append(time.perf_counter())

    poller = threading.Thread(target=poll)
    poller.start()
    parked.wait()
    time.sleep(0.05)
    sent = time.perf_counter()
    wizard.decide(dialog.id, 1, "present")
    poller.join()
    robot.end(dialog.id, "bench")
    return (returned[0] - sent) * 1000


def percentile(values: list[float], q: float) -> float:
    ordered = sorted(values)
    return ordered[min(len(ordered) - 1, int(q * len(ordered)))]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--robots", type=int, default=16)
    parser.add_argument("--turns", type=int, default=8, help="committed turns per robot")
    parser.add_argument("--countdown", type=float, default=1.0, help="default countdown (s)")
    parser.add_argument("--baseline-rounds", type=int, default=30)
    parser.add_argument(
        "--in-process",
        action="store_true",
        help="run the robots as threads of this process (their shared GIL adds to the offsets)",
    )
    args = parser.parse_args()

    from tests.fixtures import live_server
    from tests.fixtures.database import sqlite_database
    from tests.fixtures.live_server import LiveServer
    from tests.fixtures.seeding import seed_accounts

    live_server.START_TIMEOUT_SECONDS = 600.0  # a loaded shared machine starts slowly

    from ozmimic.client import RobotClient, WizardClient

    with tempfile.TemporaryDirectory() as tmp, sqlite_database(Path(tmp)) as url:
        credentials = seed_accounts(url)
        env = {"OZMIMIC_SUPERVISED_COUNTDOWN_SECONDS": str(args.countdown)}
        server = LiveServer(url, credentials, Path(tmp) / "server.log", extra_env=env)
        server.start()
        try:
            train(server)
            robot = RobotClient(server.url, credentials.robot_token)
            wizard = WizardClient(server.url, credentials.wizard_token)
            name = credentials.robot_name
            for _ in range(3):
                wizard_round(robot, wizard, name)
            baseline = [wizard_round(robot, wizard, name) for _ in range(args.baseline_rounds)]
            seen: list[dict[str, Any]] = []
            stop = threading.Event()
            listener = threading.Thread(
                target=listen, args=(server.url, server.admin_token, seen, stop), daemon=True
            )
            listener.start()
            time.sleep(0.5)
            started = time.perf_counter()
            if args.in_process:
                robots = [
                    SupervisedRobot(server.url, credentials.robot_token, name, args.turns)
                    for _ in range(args.robots)
                ]
                threads = [threading.Thread(target=r.run) for r in robots]
                for thread in threads:
                    thread.start()
                for thread in threads:
                    thread.join()
                results = [r.result() for r in robots]
            else:
                spawn = multiprocessing.get_context("spawn")
                barrier = spawn.Manager().Barrier(args.robots)
                with ProcessPoolExecutor(
                    args.robots, mp_context=spawn, initializer=_share_barrier, initargs=(barrier,)
                ) as pool:
                    for ready in [pool.submit(warm_up) for _ in range(args.robots)]:
                        ready.result()
                    started = time.perf_counter()
                    futures = [
                        pool.submit(
                            run_robot, server.url, credentials.robot_token, name, args.turns
                        )
                        for _ in range(args.robots)
                    ]
                    results = [f.result() for f in futures]
            wall = time.perf_counter() - started
            time.sleep(args.countdown + 0.5)  # a second commit would have come by now
            stop.set()
        finally:
            server.stop()
    errors = [e for r in results for e in r.errors]
    offsets = [o for r in results for o in r.offsets]
    received: Counter[tuple[int, int]] = Counter()
    waits: Counter[str] = Counter()
    for r in results:
        received.update(r.received)
        waits.update(r.waiting_for)
    committed = Counter(
        (e["dialog_id"], e["turn"])
        for e in seen
        if e["type"] == "decision" and (e["dialog_id"], e["turn"]) in received
    )
    twice = sum(1 for n in committed.values() if n > 1) + sum(1 for n in received.values() if n > 1)
    early = sum(1 for o in offsets if o < 0)
    print(f"errors: {len(errors)} {errors[:3]}")
    print(
        f"{args.robots} robots, {len(offsets)} proposals committed at their deadline in "
        f"{wall:.1f} s (countdown {args.countdown} s); dialogs ended at a confirm act: "
        f"{waits.get('confirmation', 0)}"
    )
    print(
        f"baseline (wizard decision → robot, {len(baseline)} rounds): "
        f"median {statistics.median(baseline):.1f} ms, p99 {percentile(baseline, 0.99):.1f} ms"
    )
    print(
        f"deadline → robot: median {statistics.median(offsets):.1f} ms, "
        f"max {max(offsets):.1f} ms, min {min(offsets):.1f} ms"
    )
    print(f"early: {early}; committed twice: {twice}; decision events {sum(committed.values())}")
    print(f"p99 |arrival − deadline|: {percentile([abs(o) for o in offsets], 0.99):.1f} ms")


if __name__ == "__main__":
    main()
