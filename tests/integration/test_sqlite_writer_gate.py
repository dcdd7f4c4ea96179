"""The SQLite writer gate and background WAL checkpoints, on a real SQLite file."""

from __future__ import annotations

import threading
from collections.abc import Iterator
from pathlib import Path

import pytest
from sqlalchemy import Engine, func, select, text
from tests.fixtures.database import sqlite_database

from ozmimic.auth.repository import AuditRepository
from ozmimic.db import make_engine, make_sessionmaker
from ozmimic.db.checkpoint import WalCheckpointer
from ozmimic.models import AuditEntry


@pytest.fixture
def engine(tmp_path: Path) -> Iterator[Engine]:
    with sqlite_database(tmp_path) as url:
        engine = make_engine(url, background_checkpoints=True)
        yield engine
        engine.dispose()


def _audit_count(engine: Engine) -> int:
    with make_sessionmaker(engine, readonly=True)() as session:
        return int(session.scalar(select(func.count()).select_from(AuditEntry)) or 0)


def test_concurrent_writers_all_commit_without_locked_errors(engine: Engine) -> None:
    sessions = make_sessionmaker(engine)
    errors: list[BaseException] = []

    def writer(index: int) -> None:
        try:
            for n in range(40):
                with sessions.begin() as session:
                    AuditRepository(session).record(f"writer-{index}", "test.write", str(n))
        except BaseException as error:  # collected: the assertion below names it
            errors.append(error)

    threads = [threading.Thread(target=writer, args=(i,)) for i in range(8)]
    for thread in threads:
        thread.start()
    for thread in threads:
        thread.join()
    assert errors == []
    assert _audit_count(engine) == 8 * 40


def test_a_failed_write_transaction_reopens_the_gate(engine: Engine) -> None:
    sessions = make_sessionmaker(engine)
    with pytest.raises(RuntimeError), sessions.begin() as session:
        AuditRepository(session).record("a", "test.write")
        session.flush()
        raise RuntimeError("the request failed half-way")

    # Another thread must get the write lock at once, not after the gate's 10 s timeout.
    done = threading.Event()

    def next_writer() -> None:
        with sessions.begin() as session:
            AuditRepository(session).record("b", "test.write")
        done.set()

    thread = threading.Thread(target=next_writer, daemon=True)
    thread.start()
    assert done.wait(5), "the gate stayed shut after a rollback"
    assert _audit_count(engine) == 1


def test_commits_leave_checkpoints_to_the_background_checkpointer(engine: Engine) -> None:
    sessions = make_sessionmaker(engine)
    with engine.connect() as connection:
        assert connection.exec_driver_sql("PRAGMA wal_autocheckpoint").scalar() == 0
    for n in range(50):
        with sessions.begin() as session:
            AuditRepository(session).record("w", "test.write", str(n))
    WalCheckpointer(engine).checkpoint()
    raw = engine.raw_connection()
    try:
        busy, wal_frames, checkpointed = raw.driver_connection.execute(  # type: ignore[union-attr]
            "PRAGMA wal_checkpoint(PASSIVE)"
        ).fetchone()
    finally:
        raw.close()
    assert busy == 0 and wal_frames > 0 and checkpointed == wal_frames
    assert _audit_count(engine) == 50
    with engine.connect() as connection:
        assert connection.execute(text("SELECT 1")).scalar() == 1
