"""The SQLite writer gate and background WAL checkpoints, on a real SQLite file."""

from __future__ import annotations

import sqlite3
import threading
from collections.abc import Iterator
from pathlib import Path

import pytest
from sqlalchemy import Engine, func, select, text
from tests.fixtures.database import sqlite_database

from ozmimic.auth.repository import AuditRepository
from ozmimic.db import make_engine, make_sessionmaker
from ozmimic.db.checkpoint import WalCheckpointer
from ozmimic.db.engine import SQLITE_BUSY_TIMEOUT_MS, WriterBusy, writes_without_waiting
from ozmimic.orm import AuditEntry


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


def _holding_a_write(engine: Engine) -> tuple[threading.Event, threading.Thread]:
    """A thread of this process inside a write transaction until ``release`` is set."""
    holding, release = threading.Event(), threading.Event()

    def hold() -> None:
        with make_sessionmaker(engine).begin() as session:
            AuditRepository(session).record("holder", "test.write")
            session.flush()
            holding.set()
            release.wait(30)

    thread = threading.Thread(target=hold, daemon=True)
    thread.start()
    assert holding.wait(10)
    return release, thread


def test_a_write_that_may_not_wait_is_told_which_lock_is_taken(engine: Engine) -> None:
    sessions = make_sessionmaker(engine)
    release, thread = _holding_a_write(engine)
    opened: list[str] = []
    try:
        with pytest.raises(WriterBusy) as busy, writes_without_waiting(), sessions() as session:
            AuditRepository(session).record("inline", "test.write")
            session.flush()
        gate = busy.value.gate
        assert gate is not None  # this process's own gate: wait for it, not for SQLite
        gate.when_open(lambda: opened.append(threading.current_thread().name))
        assert opened == []  # still shut: the callback waits for the holder
    finally:
        release.set()
        thread.join(10)
    assert opened == [thread.name]  # run by the thread that opened the gate
    gate.when_open(lambda: opened.append("at once"))
    assert opened[-1] == "at once"
    # Nothing of the refused write was stored; the holder's write was.
    assert _audit_count(engine) == 1


def test_a_write_that_may_not_wait_meets_another_process_lock_without_sleeping(
    engine: Engine,
) -> None:
    database = engine.url.database
    assert database is not None
    other = sqlite3.connect(database, isolation_level=None)  # as another process would
    other.execute("BEGIN IMMEDIATE")
    try:
        sessions = make_sessionmaker(engine)
        with pytest.raises(WriterBusy) as busy, writes_without_waiting(), sessions() as session:
            AuditRepository(session).record("inline", "test.write")
            session.flush()
        assert busy.value.gate is None  # SQLite's own lock: nothing in this process to await
    finally:
        other.rollback()
        other.close()
    # The pooled connection waits again as usual (the no-wait timeout was only for BEGIN).
    with engine.connect() as connection:
        timeout = connection.exec_driver_sql("PRAGMA busy_timeout").scalar()
    assert timeout == SQLITE_BUSY_TIMEOUT_MS
    with make_sessionmaker(engine).begin() as session:
        AuditRepository(session).record("after", "test.write")
    assert _audit_count(engine) == 1
