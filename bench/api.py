"""Throughput and latency of the robot turn loop against a real server (SQLite).

A load generator in a separate process drives N simulated robots through full dialogs
(wizard decision → next-action → observation, `end` at turn 8) against `ozmimic serve`:

1. **paced**: each robot spends ``--speak-seconds`` executing its act before it reports the
   observation, as a robot that speaks does: the observation call's p50/p99 at N robots;
2. **saturated**: no pause at all, so the server is the bottleneck: turns/s and requests/s;

then drives a bare FastAPI endpoint doing one comparable SQLite insert (same engine
settings) saturated at the same concurrency. Saturated latency says little by itself: N
requests always in flight make it N ÷ throughput (Little's law), for the bare endpoint too.
Prints the figures and last the throughput ratio (API requests/s ÷ bare requests/s).

    .venv/bin/python bench/api.py [--robots 64] [--seconds 20] [--speak-seconds 2]
"""

from __future__ import annotations

import argparse
import asyncio
import json
import random
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

from pydantic import BaseModel

ROOT = Path(__file__).resolve().parents[1]
sys.path[:0] = [str(ROOT), str(ROOT / "backend")]

ACTS = ["present", "present", "offer_more", "present", "offer_questions", "present", "present"]
END_AT = 8
KEEP = bool(__import__("os").environ.get("BENCH_KEEP"))


def percentile(values: list[float], q: float) -> float:
    ordered = sorted(values)
    return ordered[min(len(ordered) - 1, int(q * len(ordered)))] if ordered else float("nan")


# ---- load generator (runs in its own process) -------------------------------------------
async def _send(client: Any, stats: dict[str, Any], method: str, url: str, **kwargs: Any) -> Any:
    """A robot that retries a dropped connection (every write carries an Idempotency-Key).

    aiohttp rather than httpx: the generator's own time per request is part of every figure
    it reports, and aiohttp's is a fraction of httpx's.
    """
    import aiohttp

    for attempt in range(3):
        try:
            async with client.request(method, url, **kwargs) as response:
                body = await response.read()
                response.raise_for_status()
                return json.loads(body) if body else None
        except (aiohttp.ClientConnectionError, aiohttp.ClientPayloadError):
            stats["retries"] = stats.get("retries", 0) + 1
            if attempt == 2:
                raise
    raise AssertionError("unreachable")


async def _robot_loop(
    client: Any,
    url: str,
    robot: str,
    robot_token: str,
    wizard_token: str,
    stop_at: float,
    stats: dict[str, Any],
    speak_seconds: float = 0.0,
) -> None:
    import secrets

    robot_headers = {"Authorization": f"Bearer {robot_token}"}
    wizard_headers = {"Authorization": f"Bearer {wizard_token}"}
    if speak_seconds:  # robots do not all start speaking in the same instant
        await asyncio.sleep(random.random() * speak_seconds)
    while time.perf_counter() < stop_at:
        opened = await _send(
            client,
            stats,
            "POST",
            f"{url}/api/v1/dialogs",
            json={"robot": robot},
            headers={**robot_headers, "Idempotency-Key": secrets.token_hex(8)},
        )
        dialog = opened["id"]
        stats["requests"] += 1
        for turn in range(1, END_AT + 1):
            act = "end" if turn == END_AT else ACTS[(turn - 1) % len(ACTS)]
            await _send(
                client,
                stats,
                "POST",
                f"{url}/api/v1/dialogs/{dialog}/decisions",
                json={"turn": turn, "action": act},
                headers={**wizard_headers, "Idempotency-Key": f"d{dialog}-{turn}"},
            )
            await _send(
                client,
                stats,
                "GET",
                f"{url}/api/v1/dialogs/{dialog}/next-action",
                headers=robot_headers,
            )
            if speak_seconds:
                await asyncio.sleep(speak_seconds)
            started = time.perf_counter()
            await _send(
                client,
                stats,
                "POST",
                f"{url}/api/v1/dialogs/{dialog}/observations",
                json={"turn": turn, "user_act": "silence", "attention": True},
                headers={**robot_headers, "Idempotency-Key": f"o{dialog}-{turn}"},
            )
            stats["observation_ms"].append((time.perf_counter() - started) * 1000)
            stats["requests"] += 3
            stats["turns"] += 1
            if time.perf_counter() >= stop_at:
                return


async def _bare_loop(
    client: Any, url: str, stop_at: float, stats: dict[str, Any], speak_seconds: float = 0.0
) -> None:
    if speak_seconds:
        await asyncio.sleep(random.random() * speak_seconds)
    while time.perf_counter() < stop_at:
        if speak_seconds:
            await asyncio.sleep(speak_seconds)
        started = time.perf_counter()
        await _send(client, stats, "POST", f"{url}/insert", json={"turn": 1, "user_act": "silence"})
        stats["observation_ms"].append((time.perf_counter() - started) * 1000)
        stats["requests"] += 1
        stats["turns"] += 1


async def _generate(config: dict[str, Any]) -> dict[str, Any]:
    import aiohttp

    stats: dict[str, Any] = {"turns": 0, "requests": 0, "observation_ms": []}
    connector = aiohttp.TCPConnector(limit=config["robots"] + 4)
    timeout = aiohttp.ClientTimeout(total=60)
    async with aiohttp.ClientSession(connector=connector, timeout=timeout) as client:
        warm = time.perf_counter() + config["warmup"]
        stop = warm + config["seconds"]
        if config["kind"] == "api":
            tasks = [
                _robot_loop(
                    client,
                    config["url"],
                    f"bench-{i}",
                    config["robot_tokens"][i],
                    config["wizard_token"],
                    warm,
                    {"turns": 0, "requests": 0, "observation_ms": []},
                    config["speak_seconds"],
                )
                for i in range(config["robots"])
            ]
            await asyncio.gather(*tasks)  # warm-up: caches, connections, first pages
            tasks = [
                _robot_loop(
                    client,
                    config["url"],
                    f"bench-{i}",
                    config["robot_tokens"][i],
                    config["wizard_token"],
                    stop,
                    stats,
                    config["speak_seconds"],
                )
                for i in range(config["robots"])
            ]
        else:
            await asyncio.gather(
                *[
                    _bare_loop(
                        client,
                        config["url"],
                        warm,
                        {"turns": 0, "requests": 0, "observation_ms": []},
                        config["speak_seconds"],
                    )
                    for _ in range(config["robots"])
                ]
            )
            tasks = [
                _bare_loop(client, config["url"], stop, stats, config["speak_seconds"])
                for _ in range(config["robots"])
            ]
        started = time.perf_counter()
        await asyncio.gather(*tasks)
        stats["seconds"] = time.perf_counter() - started
    return stats


def run_generator(config: dict[str, Any]) -> dict[str, Any]:
    """Run the load generator in a separate process and read its JSON result."""
    done = subprocess.run(
        [sys.executable, __file__, "--generate"],
        input=json.dumps(config),
        capture_output=True,
        text=True,
    )
    if done.returncode != 0:
        raise RuntimeError(f"load generator failed:\n{done.stderr[-3000:]}")
    return json.loads(done.stdout.strip().splitlines()[-1])


# ---- the bare endpoint (its own server process) ---------------------------------------------
class BareBody(BaseModel):
    """The same kind of validated body an observation has."""

    turn: int
    user_act: str


def bare_app(database_url: str) -> Any:
    from fastapi import FastAPI
    from sqlalchemy import JSON, Column, Integer, MetaData, String, Table, insert

    from ozmimic.db import make_engine, make_sessionmaker

    metadata = MetaData()
    rows = Table(
        "rows",
        metadata,
        Column("id", Integer, primary_key=True),
        Column("kind", String(32)),
        Column("body", JSON),
    )

    engine = make_engine(database_url)
    metadata.create_all(engine)
    sessions = make_sessionmaker(engine)
    app = FastAPI()

    @app.post("/insert")
    def insert_row(body: BareBody) -> dict[str, int]:
        with sessions.begin() as session:
            session.execute(insert(rows).values(kind="obs", body=body.model_dump()))
        return {"turn": body.turn}

    return app


def start_bare_server(database_url: str, port: int) -> subprocess.Popen[bytes]:
    return subprocess.Popen(
        [sys.executable, __file__, "--bare-server", database_url, str(port)],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )


def wait_for(url: str, process: subprocess.Popen[bytes], timeout: float = 120.0) -> None:
    import httpx

    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if process.poll() is not None:
            raise RuntimeError(f"server {url} exited")
        try:
            httpx.get(url, timeout=1.0)
            return
        except httpx.HTTPError:
            time.sleep(0.1)
    raise RuntimeError(f"server {url} did not start")


def summary(name: str, stats: dict[str, Any], unit: str) -> str:
    ms = stats["observation_ms"]
    retried = f", {stats['retries']} retried" if stats.get("retries") else ""
    return (
        f"{name}: {stats['turns'] / stats['seconds']:.1f} {unit}/s, "
        f"{stats['requests'] / stats['seconds']:.1f} requests/s, "
        f"p50 {statistics.median(ms):.1f} ms, p99 {percentile(ms, 0.99):.1f} ms "
        f"(n={len(ms)}{retried})"
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--robots", type=int, default=64)
    parser.add_argument("--seconds", type=float, default=20.0)
    parser.add_argument("--warmup", type=float, default=3.0)
    parser.add_argument(
        "--speak-seconds", type=float, default=2.0, help="A paced robot's time per act."
    )
    parser.add_argument("--paced-seconds", type=float, default=30.0)
    args = parser.parse_args()

    from tests.fixtures.database import sqlite_database
    from tests.fixtures.live_server import LiveServer, free_port
    from tests.fixtures.seeding import seed_accounts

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
        log_dir = Path(tempfile.mkdtemp(prefix="ozmimic-bench-")) if KEEP else Path(tmp)
        # Retraining is measured by bench/retrain.py; here it would take the second core.
        server = LiveServer(
            url, credentials, log_dir / "server.log", extra_env={"OZMIMIC_SCHEDULER": "false"}
        )
        server.start()
        robots = {
            "kind": "api",
            "url": server.url,
            "robots": args.robots,
            "warmup": args.warmup,
            "robot_tokens": robot_tokens,
            "wizard_token": credentials.wizard_token,
        }
        try:
            paced = run_generator(
                {
                    **robots,
                    "seconds": args.paced_seconds,
                    "speak_seconds": args.speak_seconds,
                    "warmup": max(args.warmup, args.speak_seconds * 2),
                }
            )
            api = run_generator({**robots, "seconds": args.seconds, "speak_seconds": 0.0})
        finally:
            server.stop()
        port = free_port()
        bare_url = f"sqlite:///{Path(tmp) / 'bare.db'}"
        bare = start_bare_server(bare_url, port)
        try:
            wait_for(f"http://127.0.0.1:{port}/docs", bare)
            clients = {"kind": "bare", "url": f"http://127.0.0.1:{port}", "robots": args.robots}
            bare_paced = run_generator(
                {
                    **clients,
                    "seconds": args.paced_seconds,
                    "speak_seconds": args.speak_seconds,
                    "warmup": max(args.warmup, args.speak_seconds * 2),
                }
            )
            baseline = run_generator(
                {**clients, "seconds": args.seconds, "warmup": args.warmup, "speak_seconds": 0.0}
            )
        finally:
            bare.terminate()
            bare.wait(10)
    print(f"{args.robots} concurrent robots, SQLite, load generator in its own process")
    print(
        summary(
            f"paced ({args.speak_seconds:g} s per act), {args.paced_seconds:.0f} s", paced, "turns"
        )
    )
    print(summary(f"saturated ozmimic turn loop, {args.seconds:.0f} s", api, "turns"))
    print(
        summary(
            f"bare insert, each client idle {args.speak_seconds:g} s between calls",
            bare_paced,
            "inserts",
        )
    )
    print(summary("saturated bare FastAPI insert endpoint", baseline, "inserts"))
    turn_ratio = (api["turns"] / api["seconds"]) / (baseline["turns"] / baseline["seconds"])
    print(f"turns/s ÷ bare inserts/s: {turn_ratio:.2f} (a turn is 3 requests)")
    ratio = (api["requests"] / api["seconds"]) / (baseline["requests"] / baseline["seconds"])
    print(f"throughput ratio (API requests/s ÷ bare requests/s): {ratio:.2f}")


if __name__ == "__main__":
    if len(sys.argv) >= 2 and sys.argv[1] == "--generate":
        import uvloop  # the server runs on uvloop too (uvicorn's default when installed)

        with asyncio.Runner(loop_factory=uvloop.new_event_loop) as runner:
            print(json.dumps(runner.run(_generate(json.loads(sys.stdin.read())))))
    elif len(sys.argv) >= 2 and sys.argv[1] == "--bare-server":
        import uvicorn

        uvicorn.run(
            bare_app(sys.argv[2]),
            host="127.0.0.1",
            port=int(sys.argv[3]),
            log_level="warning",
            access_log=False,
        )
    else:
        main()
