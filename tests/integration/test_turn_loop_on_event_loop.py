"""On SQLite the turn loop's writes run on the event loop: a write lock that is taken must
make them wait without stopping the loop, and lose or double nothing (real SQLite file)."""

from __future__ import annotations

import sqlite3
import threading
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import httpx
import pytest
from fastapi.testclient import TestClient
from sqlalchemy import func, select
from tests.fixtures.app import Api, make_settings
from tests.fixtures.database import sqlite_database
from tests.fixtures.live_server import LiveServer
from tests.fixtures.seeding import seed_accounts

from ozmimic.app import create_app
from ozmimic.auth.repository import AuditRepository
from ozmimic.orm import AuditEntry, Turn


@pytest.fixture
def sqlite_api(tmp_path: Path) -> Iterator[Api]:
    with sqlite_database(tmp_path) as url:
        credentials = seed_accounts(url)
        with TestClient(create_app(make_settings(url))) as client:
            yield Api(client, credentials, url)


def _decided_dialog(robot: Any, wizard: Any) -> int:
    opened = robot.post("/api/v1/dialogs", json={"robot": "robot-1"})
    assert opened.status_code == 201, opened.text
    dialog_id = int(opened.json()["id"])
    decided = wizard.post(
        f"/api/v1/dialogs/{dialog_id}/decisions", json={"turn": 1, "action": "present"}
    )
    assert decided.status_code == 200, decided.text
    return dialog_id


def _observe_in_thread(post: Any, dialog_id: int) -> tuple[threading.Thread, list[Any]]:
    answers: list[Any] = []

    def observe() -> None:
        answers.append(
            post(
                f"/api/v1/dialogs/{dialog_id}/observations",
                json={"turn": 1, "user_act": "silence", "attention": True},
                headers={"Idempotency-Key": f"held-{dialog_id}"},
            )
        )

    thread = threading.Thread(target=observe, daemon=True)
    thread.start()
    return thread, answers


def test_a_write_waits_for_this_process_lock_while_the_loop_serves(sqlite_api: Api) -> None:
    dialog_id = _decided_dialog(sqlite_api.robot, sqlite_api.wizard)
    runtime = sqlite_api.client.app.state.runtime  # type: ignore[attr-defined]
    holding, release, released = threading.Event(), threading.Event(), threading.Event()

    def hold_the_write_lock() -> None:  # as a long non-turn write (an import) would
        with runtime.sessionmaker.begin() as session:
            AuditRepository(session).record("holder", "test.hold")
            session.flush()
            holding.set()
            release.wait(30)
        released.set()

    holder = threading.Thread(target=hold_the_write_lock, daemon=True)
    holder.start()
    assert holding.wait(10)
    observer, answers = _observe_in_thread(sqlite_api.robot.post, dialog_id)
    try:
        # The loop answers while the observation waits for the lock: nothing blocks it.
        assert sqlite_api.client.get("/health").status_code == 200
        polled = sqlite_api.robot.get(f"/api/v1/dialogs/{dialog_id}/next-action")
        assert polled.status_code == 200 and polled.json()["turn"] == 1
        assert not released.is_set() and observer.is_alive()
    finally:
        release.set()
    observer.join(15)
    holder.join(15)
    assert answers and answers[0].status_code == 200, answers and answers[0].text
    assert answers[0].json()["next_turn"] == 2
    with runtime.read_sessionmaker() as session:
        observed = session.scalar(
            select(func.count())
            .select_from(Turn)
            .where(Turn.dialog_id == dialog_id, Turn.observed_at.is_not(None))
        )
        held = session.scalar(
            select(func.count()).select_from(AuditEntry).where(AuditEntry.action == "test.hold")
        )
    assert (observed, held) == (1, 1)


def test_a_write_waits_for_another_process_lock_while_the_loop_serves(
    live_server: LiveServer,
) -> None:
    headers = {"Authorization": f"Bearer {live_server.robot_token}"}
    wizard_headers = {"Authorization": f"Bearer {live_server.credentials.wizard_token}"}
    with (
        httpx.Client(base_url=live_server.url, headers=headers, timeout=30) as robot,
        httpx.Client(base_url=live_server.url, headers=wizard_headers, timeout=30) as wizard,
    ):
        dialog_id = _decided_dialog(robot, wizard)
        database = live_server.database_url.removeprefix("sqlite:///")
        other = sqlite3.connect(database, isolation_level=None)  # this test is another process
        other.execute("BEGIN IMMEDIATE")
        try:
            observer, answers = _observe_in_thread(robot.post, dialog_id)
            assert robot.get("/health").status_code == 200
            polled = robot.get(f"/api/v1/dialogs/{dialog_id}/next-action")
            assert polled.status_code == 200 and polled.json()["action"] == "present"
            assert observer.is_alive()  # still waiting for the lock this test holds
        finally:
            other.rollback()
            other.close()
        observer.join(15)
        assert answers and answers[0].status_code == 200, answers and answers[0].text
        retried = robot.post(
            f"/api/v1/dialogs/{dialog_id}/observations",
            json={"turn": 1, "user_act": "silence", "attention": True},
            headers={"Idempotency-Key": f"held-{dialog_id}"},
        )
        assert retried.json() == answers[0].json()
        turns = robot.get(f"/api/v1/dialogs/{dialog_id}").json()["turns"]
    assert [(t["turn"], t["observed_at"] is not None) for t in turns] == [(1, True), (2, False)]
