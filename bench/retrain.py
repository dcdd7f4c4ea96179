"""One retrain (EM + policy + held-out evaluation) on 80 recorded dialogs while 16 simulated
robots keep posting turns to the same server.

The server (`ozmimic serve --no-scheduler`, SQLite) runs the retrain the way the scheduler
does, in its niced retrain process; the robots are a load generator in a separate process.
Each robot spends ``--speak-seconds`` executing an act before it reports the observation,
as a robot that speaks does (with no pause at all, 16 requests always in flight make any
latency 16 ÷ throughput). The retrain runs ``--retrains`` times in a row, so that enough
turns overlap one; the robots' observation-call latency during the retrains is compared
with the same robots' latency before them, in the same run. Prints the retrain's seconds
(inside the job, and the wall time of the API call), both p99s and their ratio, and last
the p99 during the retrains. Goals: retrain under 2 s, p99 during it under 50 ms.

    .venv/bin/python bench/retrain.py [--robots 16] [--dialogs 80] [--baseline 8]
        [--speak-seconds 0.5] [--retrains 30]
"""

from __future__ import annotations

import argparse
import asyncio
import json
import os
import random
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
sys.path[:0] = [str(ROOT), str(ROOT / "backend")]

ACTS = ["present", "offer_more", "present", "offer_questions", "present", "resume_present"]
REPLIES = {"offer_more": "affirm", "offer_questions": "negate"}


def percentile(values: list[float], q: float) -> float:
    ordered = sorted(values)
    return ordered[min(len(ordered) - 1, int(q * len(ordered)))] if ordered else float("nan")


# ---- load generator (its own process) ------------------------------------------------------
async def _call(client: Any, method: str, url: str, body: Any, headers: dict[str, str]) -> Any:
    # aiohttp, as in bench/api.py: the generator's own time is part of every latency it reports.
    async with client.request(method, url, json=body, headers=headers) as response:
        payload = await response.read()
        response.raise_for_status()
        return json.loads(payload) if payload else None


async def _robot(client: Any, config: dict[str, Any], index: int, samples: list[Any]) -> None:
    """Dialogs that never end during the run, so the retrain window stays the recorded 80."""
    url = config["url"]
    robot = {"Authorization": f"Bearer {config['robot_tokens'][index]}"}
    wizard = {"Authorization": f"Bearer {config['wizard_token']}"}
    opened = await _call(
        client, "POST", f"{url}/api/v1/dialogs", {"robot": f"bench-{index}"}, robot
    )
    dialog = opened["id"]
    turn = 0
    stop = Path(config["stop_file"])
    speak = config["speak_seconds"]
    await asyncio.sleep(random.random() * speak)  # robots do not all speak in step
    while not stop.exists():
        turn += 1
        act = ACTS[(turn - 1) % len(ACTS)]
        await _call(
            client,
            "POST",
            f"{url}/api/v1/dialogs/{dialog}/decisions",
            {"turn": turn, "action": act},
            wizard,
        )
        await _call(client, "GET", f"{url}/api/v1/dialogs/{dialog}/next-action", None, robot)
        await asyncio.sleep(speak)
        started_wall, started = time.time(), time.perf_counter()
        await _call(
            client,
            "POST",
            f"{url}/api/v1/dialogs/{dialog}/observations",
            {"turn": turn, "user_act": REPLIES.get(act, "silence"), "attention": True},
            {**robot, "Idempotency-Key": f"{dialog}-{turn}"},
        )
        samples.append((started_wall, (time.perf_counter() - started) * 1000.0, time.time()))


async def _generate(config: dict[str, Any]) -> list[Any]:
    import aiohttp

    samples: list[Any] = []
    connector = aiohttp.TCPConnector(limit=config["robots"] + 4)
    timeout = aiohttp.ClientTimeout(total=60)
    async with aiohttp.ClientSession(connector=connector, timeout=timeout) as client:
        await asyncio.gather(*[_robot(client, config, i, samples) for i in range(config["robots"])])
    return samples


# ---- the benchmark -----------------------------------------------------------------------------
def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--robots", type=int, default=16)
    parser.add_argument("--dialogs", type=int, default=80)
    parser.add_argument("--baseline", type=float, default=8.0, help="seconds before the retrain")
    parser.add_argument("--speak-seconds", type=float, default=0.5, help="a robot's time per act")
    parser.add_argument("--retrains", type=int, default=30)
    args = parser.parse_args()

    import httpx
    from tests.fixtures.database import sqlite_database
    from tests.fixtures.live_server import LiveServer
    from tests.fixtures.seeding import seed_accounts
    from tests.integration.retrain_helpers import record_dialogs, simulated_dialogs

    from ozmimic.auth import service
    from ozmimic.db import make_engine, make_sessionmaker

    with tempfile.TemporaryDirectory() as tmp, sqlite_database(Path(tmp)) as url:
        credentials = seed_accounts(url)
        engine = make_engine(url)
        with make_sessionmaker(engine).begin() as session:
            robot_tokens = [
                service.create_token(session, f"bench-{i}", "robot", f"bench-{i}", "bench")[1]
                for i in range(args.robots)
            ]
        engine.dispose()
        server = LiveServer(
            url,
            credentials,
            Path(os.environ.get("BENCH_LOG") or Path(tmp) / "server.log"),
            extra_env={"OZMIMIC_SCHEDULER": "false", "OZMIMIC_HORIZON_DIALOGS": str(args.dialogs)},
        )
        server.start()
        admin = httpx.Client(
            base_url=server.url,
            headers={"Authorization": f"Bearer {credentials.admin_token}"},
            timeout=300,
        )
        try:
            # The recorded dialogs (version 1 exists once the server has started).
            record_dialogs(url, simulated_dialogs(args.dialogs, seed=0))
            # A first retrain starts the retrain process and gives the gate a policy to beat,
            # as in a server that has been learning for a while.
            first = admin.post("/api/v1/models/retrain", json={})
            first.raise_for_status()
            stop_file = Path(tmp) / "stop"
            config = {
                "url": server.url,
                "robots": args.robots,
                "robot_tokens": robot_tokens,
                "wizard_token": credentials.wizard_token,
                "stop_file": str(stop_file),
                "speak_seconds": args.speak_seconds,
            }
            generator = subprocess.Popen(
                [sys.executable, __file__, "--generate"],
                stdin=subprocess.PIPE,
                stdout=subprocess.PIPE,
                text=True,
            )
            assert generator.stdin is not None
            generator.stdin.write(json.dumps(config))
            generator.stdin.close()
            time.sleep(args.baseline)
            windows: list[tuple[float, float]] = []
            walls: list[float] = []
            for _ in range(args.retrains):
                retrain_started = time.time()
                measured = admin.post("/api/v1/models/retrain", json={})
                windows.append((retrain_started, time.time()))
                measured.raise_for_status()
                walls.append(windows[-1][1] - retrain_started)
                time.sleep(0.5)
            time.sleep(0.5)
            stop_file.touch()
            assert generator.stdout is not None
            out = generator.stdout.read()
            if generator.wait(120) != 0:
                raise RuntimeError("load generator failed")
        finally:
            admin.close()
            server.stop()
    samples = json.loads(out.strip().splitlines()[-1])
    # The first second is connection set-up and the dialogs' first turns.
    begin = min(t for t, _, _ in samples) + 1.0
    first_retrain = windows[0][0]
    before = [ms for t, ms, _ in samples if begin <= t and t + ms / 1000 < first_retrain]

    def overlaps_a_retrain(started: float, ended: float) -> bool:
        return any(started <= stop and ended >= start for start, stop in windows)

    during = [ms for t, ms, ended in samples if overlaps_a_retrain(t, ended)]
    version = measured.json()["version"]
    job_seconds = version["timings"]["total_seconds"]
    wall = statistics.median(walls)
    p99_before, p99_during = percentile(before, 0.99), percentile(during, 0.99)
    print(
        f"{args.robots} robots posting turns ({args.speak_seconds:g} s per act), SQLite; "
        f"{args.retrains} retrains on {version['n_dialogs']} recorded dialogs "
        f"({version['metrics']['n_examples']} labeled turns), H = {args.dialogs}"
    )
    stages = ", ".join(
        f"{k.removesuffix('_seconds')} {v:.2f}"
        for k, v in version["timings"].items()
        if k != "total_seconds"
    )
    idle = first.json()["version"]["timings"]["total_seconds"]
    print(f"last retrain: {job_seconds:.2f} s in the job ({stages}); median API call {wall:.2f} s")
    print(f"the same retrain with no robots (the warm-up one): {idle:.2f} s")
    print(
        f"observation p99 before the retrain: {p99_before:.1f} ms ({len(before)} turns); "
        f"during them: {p99_during:.1f} ms ({len(during)} turns overlapping one); "
        f"ratio {p99_during / p99_before:.2f}"
    )
    print(f"robots' p99 during the retrains: {p99_during:.1f} ms")


if __name__ == "__main__":
    if len(sys.argv) >= 2 and sys.argv[1] == "--generate":
        import uvloop

        with asyncio.Runner(loop_factory=uvloop.new_event_loop) as runner:
            print(json.dumps(runner.run(_generate(json.loads(sys.stdin.read())))))
    else:
        main()
