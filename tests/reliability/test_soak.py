"""Soak (bounded, loopback): 64 robots run 1,000 dialogs while retraining runs; not one
turn lost or doubled, and the server's memory stays within a bound."""

from __future__ import annotations

import threading
import time
from typing import Any

import httpx
import psutil
import pytest
from tests.fixtures.live_server import LiveServer
from tests.reliability.fleet import Fleet
from tests.reliability.test_faults import check_exactly_once

ROBOTS = 64
DIALOGS = 1000
# RSS steps up once when the first trained policy is loaded (scikit-learn and SciPy are
# imported then, ~130 MB); over the second half of the run, growth beyond this bound means
# a leak (turn state lives in the database, not in memory).
RSS_GROWTH_BOUND_MB = 60.0
RSS_CEILING_MB = 900.0


@pytest.mark.slow
def test_soak_64_robots_1000_dialogs_with_retraining(live_server_factory: Any) -> None:
    server: LiveServer = live_server_factory(
        OZMIMIC_RETRAIN_EVERY_DIALOGS="250", OZMIMIC_LOG_LEVEL="WARNING"
    )
    assert server.process is not None
    process = psutil.Process(server.process.pid)
    budgets = [DIALOGS // ROBOTS + (1 if i < DIALOGS % ROBOTS else 0) for i in range(ROBOTS)]
    assert sum(budgets) == DIALOGS
    fleet = Fleet(server.url, server.admin_token, robots=ROBOTS, turns_per_dialog=3)
    samples: list[tuple[int, float]] = []
    sampling = threading.Event()

    def sample() -> None:
        while not sampling.is_set():
            samples.append((len(fleet.finished), process.memory_info().rss / 2**20))
            time.sleep(0.5)

    sampler = threading.Thread(target=sample)
    sampler.start()
    started = time.monotonic()
    try:
        fleet.start(budgets)
        fleet.join(timeout=600)
    finally:
        sampling.set()
        sampler.join()
    seconds = time.monotonic() - started
    assert len(fleet.finished) == DIALOGS
    check_exactly_once(server.database_url, fleet)
    assert len(fleet.acks) == DIALOGS * 3
    with httpx.Client(
        base_url=server.url,
        headers={"Authorization": f"Bearer {server.admin_token}"},
        timeout=60,
    ) as http:
        versions = http.get("/api/v1/models").json()
        metrics = http.get("/metrics").text
    retrained = [v for v in versions if v["source"] != "handcrafted"]
    assert retrained, "no retrain ran during the soak"
    assert "ozmimic_retrain_duration_seconds_count" in metrics
    warm = [rss for finished, rss in samples if finished >= DIALOGS // 2]
    assert warm, "no memory sample after warm-up"
    growth = max(warm) - warm[0]
    series = {finished // 50 * 50: round(rss) for finished, rss in samples}
    print("RSS MB by dialogs finished:", series)
    print(
        f"soak: {DIALOGS} dialogs, {len(fleet.acks)} turns in {seconds:.0f} s; "
        f"RSS warm {warm[0]:.0f} MB, max {max(warm):.0f} MB; {len(retrained)} retrains"
    )
    assert growth < RSS_GROWTH_BOUND_MB, f"RSS grew {growth:.0f} MB over the second half"
    assert max(warm) < RSS_CEILING_MB
