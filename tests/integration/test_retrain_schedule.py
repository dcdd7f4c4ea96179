"""The scheduler in a running app: a retrain after every E ended dialogs; a killed retrain."""

from __future__ import annotations

import os
import signal
import threading
import time
from collections.abc import Iterator
from typing import Any

import psycopg
import pytest
from fastapi.testclient import TestClient
from sqlalchemy.engine import make_url
from tests.fixtures.app import Api, make_settings
from tests.fixtures.seeding import seed_accounts
from tests.integration.helpers import run_dialog
from tests.integration.retrain_helpers import record_dialogs, simulated_dialogs

from ozmimic.app import create_app
from ozmimic.retraining import RetrainJob, RetrainLock, RetrainOutcome

E = 3


def wait_for(predicate: Any, timeout: float, step: float = 0.1) -> Any:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        value = predicate()
        if value:
            return value
        time.sleep(step)
    return predicate()


@pytest.fixture
def scheduled_api(database_url: str) -> Iterator[Api]:
    credentials = seed_accounts(database_url)
    settings = make_settings(
        database_url,
        retrain_every_dialogs=E,
        retrain_check_seconds=0.2,
        retrain_holdout_every=2,
        retrain_executor="thread",
    )
    with TestClient(create_app(settings)) as client:
        yield Api(client, credentials, database_url)


def retrained(api: Api) -> list[dict[str, Any]]:
    listed = api.admin.get("/api/v1/models")
    assert listed.status_code == 200
    return [v for v in listed.json() if v["source"] == "retrain"]


def test_scheduler_retrains_after_every_e_ended_dialogs(scheduled_api: Api) -> None:
    api, name = scheduled_api, scheduled_api.credentials.robot_name
    for _ in range(E - 1):
        run_dialog(api.robot, api.wizard, name)
    # A dialog still open while the retrain runs: two turns done.
    open_id = api.robot.post("/api/v1/dialogs", json={"robot": name}).json()["id"]
    for turn in (1, 2):
        decided = api.wizard.post(
            f"/api/v1/dialogs/{open_id}/decisions", json={"turn": turn, "action": "present"}
        )
        assert decided.status_code == 200
        observed = api.robot.post(
            f"/api/v1/dialogs/{open_id}/observations",
            json={"turn": turn, "user_act": "silence"},
            headers={"Idempotency-Key": f"open-{turn}"},
        )
        assert observed.status_code == 200
    before = api.wizard.get(f"/api/v1/dialogs/{open_id}").json()["turns"]
    time.sleep(1.0)  # five checks of the scheduler
    assert retrained(api) == [], "retrained before E dialogs had ended"
    ids = [run_dialog(api.robot, api.wizard, name)[0]]
    versions = wait_for(lambda: retrained(api), timeout=30)
    assert len(versions) == 1
    version = versions[0]
    # The open dialog's stored turns are untouched; its next turn uses the new version.
    after = api.wizard.get(f"/api/v1/dialogs/{open_id}").json()["turns"]
    assert after == before
    assert [t["model_version_id"] for t in after] == [1, 1, 1]
    decided = api.wizard.post(
        f"/api/v1/dialogs/{open_id}/decisions", json={"turn": 3, "action": "present"}
    )
    assert decided.status_code == 200
    observed = api.robot.post(
        f"/api/v1/dialogs/{open_id}/observations",
        json={"turn": 3, "user_act": "silence"},
        headers={"Idempotency-Key": "open-3"},
    )
    assert observed.status_code == 200
    turns = api.wizard.get(f"/api/v1/dialogs/{open_id}").json()["turns"]
    assert turns[3]["model_version_id"] == version["id"]
    # dagger dialogs opened without β take the version's β_{i+1} (until_full: β_1 = 1).
    dagger = api.robot.post("/api/v1/dialogs", json={"robot": name, "mode": "dagger"}).json()
    assert version["dagger_beta"] == 1.0 and dagger["beta"] == version["dagger_beta"]
    assert version["trigger"] == f"dialogs:{E}" and version["created_by"] == "scheduler"
    assert version["active"] and version["has_policy"]
    assert ids[0] in version["data_window"] and len(version["data_window"]) == E
    assert version["metrics"]["n_examples"] > 0 and version["timings"]["total_seconds"] > 0
    active = api.wizard.get("/api/v1/models/active").json()
    assert active["version"]["id"] == version["id"]
    # The next E dialogs trigger the next retrain, and not before.
    for _ in range(E):
        run_dialog(api.robot, api.wizard, name)
    versions = wait_for(lambda: len(retrained(api)) == 2 and retrained(api), timeout=30)
    assert versions and versions[1]["iteration"] == 2 and versions[1]["parent_id"] == version["id"]


@pytest.mark.postgres
def test_killed_retrain_process_leaves_active_version_serving_and_nothing_written(
    tmp_path: Any,
) -> None:
    from tests.fixtures.database import postgres_database

    with postgres_database() as url:
        credentials = seed_accounts(url)
        settings = make_settings(url, scheduler=False, retrain_executor="process")
        with TestClient(create_app(settings)) as client:
            record_dialogs(url, simulated_dialogs(12, seed=11))
            api = Api(client, credentials, url)
            executor = client.app.state.background.executor  # type: ignore[attr-defined]
            conninfo = make_url(url).set(drivername="postgresql").render_as_string(False)
            outcome: list[RetrainOutcome] = []
            with psycopg.connect(conninfo) as blocker:
                # Hold the version table so the retrain process blocks reading the active
                # version (this process, which stores, reads no version meanwhile).
                blocker.execute("LOCK TABLE model_versions IN ACCESS EXCLUSIVE MODE")
                worker = threading.Thread(
                    target=lambda: outcome.append(executor.run(RetrainJob(trigger="test")))
                )
                worker.start()
                with psycopg.connect(conninfo, autocommit=True) as probe:

                    def reader_waiting() -> bool:
                        row = probe.execute(
                            "SELECT count(*) FROM pg_stat_activity WHERE wait_event_type = "
                            "'Lock' AND query ILIKE 'SELECT%FROM model_versions%'"
                        ).fetchone()
                        return bool(row and row[0])

                    assert wait_for(reader_waiting, timeout=60), "retrain never started reading"
                    pids = executor.child_pids()
                    assert len(pids) == 1
                    os.kill(pids[0], signal.SIGKILL)
                    worker.join(30)
                    assert outcome and outcome[0].status == "failed"
                    assert "died" in outcome[0].reason
                blocker.rollback()
            listed = api.admin.get("/api/v1/models").json()
            assert [v["id"] for v in listed] == [1]
            opened = api.robot.post(
                "/api/v1/dialogs", json={"robot": credentials.robot_name, "mode": "wizard"}
            )
            assert opened.status_code == 201 and opened.json()["model_version_id"] == 1
            # The lock died with the process: another retrain may start at once.
            lock = RetrainLock(client.app.state.runtime.engine)  # type: ignore[attr-defined]
            assert wait_for(lock.acquire, timeout=10), "the dead retrain still holds the lock"
            lock.release()


def test_interval_trigger_retrains_only_when_dialogs_ended_since(database_url: str) -> None:
    from ozmimic.app import build_runtime
    from ozmimic.registry.service import ensure_handcrafted_model
    from ozmimic.retraining import RetrainExecutor, RetrainRunner, RetrainScheduler

    settings = make_settings(database_url, retrain_interval_minutes=30, retrain_executor="thread")
    runtime = build_runtime(settings)
    try:
        with runtime.sessionmaker.begin() as session:
            ensure_handcrafted_model(session, runtime.domain)
        runner = RetrainRunner(settings, runtime.engine, runtime.domain)
        scheduler = RetrainScheduler(
            settings, runtime.read_sessionmaker, RetrainExecutor(settings, runner)
        )
        assert scheduler.run_interval() is None  # nothing ended yet
        record_dialogs(database_url, simulated_dialogs(4, seed=12))
        outcome = scheduler.run_interval()
        assert outcome is not None and outcome.status == "activated", outcome
        assert scheduler.run_interval() is None  # no new dialog since that retrain
        with runtime.read_sessionmaker() as session:
            from ozmimic.registry.repository import ModelVersionRepository

            stored = ModelVersionRepository(session).get(outcome.version_id or 0)
            assert stored is not None and stored.trigger == "interval:30min"
    finally:
        runtime.engine.dispose()


def test_ozmimic_worker_retrains_without_http_and_stops_on_sigterm(tmp_path: Any) -> None:
    import subprocess
    import sys

    from sqlalchemy import create_engine, text
    from tests.fixtures.database import sqlite_database

    with sqlite_database(tmp_path) as url:
        env = {
            **os.environ,
            "OZMIMIC_DATABASE_URL": url,
            "OZMIMIC_RETRAIN_EVERY_DIALOGS": "5",
            "OZMIMIC_RETRAIN_CHECK_SECONDS": "0.3",
            "OZMIMIC_RETRAIN_EXECUTOR": "thread",
            "OZMIMIC_LOG_FORMAT": "text",
        }
        log = (tmp_path / "worker.log").open("wb")
        worker = subprocess.Popen(
            [sys.executable, "-m", "ozmimic", "worker"], env=env, stdout=log, stderr=log
        )
        engine = create_engine(url)
        try:

            def versions() -> list[Any]:
                with engine.connect() as connection:
                    return list(
                        connection.execute(text("SELECT id, trigger FROM model_versions")).all()
                    )

            # The worker seeds version 1 (it migrates and starts like a server, minus HTTP).
            assert wait_for(versions, timeout=60), (tmp_path / "worker.log").read_text()
            record_dialogs(url, simulated_dialogs(4, seed=13))
            time.sleep(1.5)
            assert len(versions()) == 1, "retrained before E dialogs had ended"
            record_dialogs(url, simulated_dialogs(1, seed=14))
            rows = wait_for(lambda: len(versions()) == 2 and versions(), timeout=60)
            assert rows and rows[-1][1] == "dialogs:5", (tmp_path / "worker.log").read_text()
            worker.send_signal(signal.SIGTERM)
            assert worker.wait(30) == 0
        finally:
            if worker.poll() is None:
                worker.kill()
            log.close()
            engine.dispose()
