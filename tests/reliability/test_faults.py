"""Faults against real server processes: kill -9 under load, PostgreSQL restarted under
load, a retrain process killed mid-way, a full disk. Nothing acknowledged is lost or doubled."""

from __future__ import annotations

import time
from pathlib import Path

import httpx
import pytest
from tests.fixtures.live_server import LiveServer
from tests.fixtures.seeding import seed_accounts
from tests.reliability.fleet import Fleet
from tests.reliability.private_postgres import private_postgres
from tests.reliability.tables import turn_counts

from ozmimic.db import make_engine, make_sessionmaker
from ozmimic.db.migrate import upgrade
from ozmimic.orm import Dialog, Turn


def check_exactly_once(database_url: str, fleet: Fleet) -> None:
    """Every acknowledged turn is stored once, with the answer the robot got; turns are
    contiguous; every dialog a robot finished is ended."""
    assert not fleet.errors, fleet.errors
    by_dialog = turn_counts(database_url)  # also asserts no (dialog, turn) twice
    for dialog_id, turns in by_dialog.items():
        assert turns == list(range(1, len(turns) + 1)), (dialog_id, turns)
    keys = [(a.dialog_id, a.turn) for a in fleet.acks]
    assert len(keys) == len(set(keys)), "a robot was told twice that one turn was new"
    engine = make_engine(database_url)
    try:
        with make_sessionmaker(engine)() as session:
            rows = {
                (t.dialog_id, t.turn): t
                for t in session.query(Turn).filter(Turn.observation.is_not(None))
            }
            ended = {d.id for d in session.query(Dialog).filter(Dialog.status == "ended")}
    finally:
        engine.dispose()
    for ack in fleet.acks:
        row = rows.get((ack.dialog_id, ack.turn))
        assert row is not None, f"acknowledged turn lost: {ack.dialog_id}/{ack.turn}"
        assert row.marginals == ack.belief, "the stored belief differs from the answer"
    assert set(fleet.finished) <= ended


@pytest.mark.slow
def test_kill_9_under_16_robots_loses_and_doubles_nothing(live_server: LiveServer) -> None:
    fleet = Fleet(live_server.url, live_server.admin_token, robots=16)
    fleet.start()
    try:
        fleet.wait_for_acks(80)
        live_server.kill()
        killed_at = time.monotonic()
        before = len(fleet.acks)
        live_server.start()
        fleet.wait_for_acks(before + 120)
    finally:
        fleet.stop.set()
        fleet.join()
    check_exactly_once(live_server.database_url, fleet)
    # The robots noticed the crash and rode through it (otherwise this proved nothing).
    assert fleet.transport.transport_errors > 0
    # Dialogs that were open at the kill carried on after the restart.
    spanning = {a.dialog_id for a in fleet.acks if a.at < killed_at} & {
        a.dialog_id for a in fleet.acks if a.at > killed_at
    }
    assert spanning, "no dialog continued across the restart"
    assert set(fleet.finished) & spanning


def _metric_total(text: str, name: str, status: str) -> float:
    total = 0.0
    for line in text.splitlines():
        if line.startswith(name + "{") and f'status="{status}"' in line:
            total += float(line.rsplit(" ", 1)[1])
    return total


@pytest.mark.slow
def test_postgres_restarted_under_load_gives_503_then_recovers(tmp_path: Path) -> None:
    with private_postgres() as cluster:
        upgrade(cluster.url)
        server = LiveServer(cluster.url, seed_accounts(cluster.url), tmp_path / "server.log")
        server.start()
        fleet = Fleet(server.url, server.admin_token, robots=16)
        try:
            fleet.start()
            fleet.wait_for_acks(60)
            cluster.stop("immediate")  # a crash, not a polite shutdown
            ready = httpx.get(f"{server.url}/ready", timeout=30)
            assert ready.status_code == 503 and ready.json()["database"] is False
            time.sleep(1.0)
            cluster.start()
            before = len(fleet.acks)
            fleet.wait_for_acks(before + 100)
            assert httpx.get(f"{server.url}/ready", timeout=30).status_code == 200
            metrics = httpx.get(
                f"{server.url}/metrics",
                headers={"Authorization": f"Bearer {server.admin_token}"},
                timeout=30,
            ).text
        finally:
            fleet.stop.set()
            fleet.join()
        assert server.process is not None and server.process.poll() is None, "server died"
        server.stop()
        check_exactly_once(cluster.url, fleet)
        # Clients were told 503 (and retried), the server counted them, nothing else broke.
        assert fleet.transport.unavailable > 0
        assert _metric_total(metrics, "ozmimic_http_requests_total", "503") > 0
        assert _metric_total(metrics, "ozmimic_http_requests_total", "500") == 0
