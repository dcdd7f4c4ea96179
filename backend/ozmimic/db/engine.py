"""Engine construction: SQLite gets WAL, a busy timeout and foreign keys; PostgreSQL a pool."""

from __future__ import annotations

import threading
from pathlib import Path
from typing import Any

from sqlalchemy import Engine, create_engine, event
from sqlalchemy.engine import make_url
from sqlalchemy.orm import Session, sessionmaker

SQLITE_BUSY_TIMEOUT_MS = 10_000
READONLY_OPTION = "ozmimic_readonly"
SERIALIZED_OPTION = "ozmimic_serialized"
_HOLDS_WRITER_LOCK = "ozmimic_holds_writer_lock"


def _prepare_sqlite_file(url: str) -> None:
    database = make_url(url).database
    if database and database != ":memory:":
        Path(database).parent.mkdir(parents=True, exist_ok=True)


def make_engine(url: str, **kwargs: Any) -> Engine:
    if url.startswith("sqlite"):
        _prepare_sqlite_file(url)
        engine = create_engine(
            url,
            connect_args={"check_same_thread": False, "timeout": SQLITE_BUSY_TIMEOUT_MS / 1000},
            **kwargs,
        )
        _configure_sqlite(engine)
        return engine
    kwargs.setdefault("pool_size", 10)
    kwargs.setdefault("max_overflow", 30)
    kwargs.setdefault("pool_pre_ping", True)
    return create_engine(url, **kwargs)


def _configure_sqlite(engine: Engine) -> None:
    # SQLite has one writer at a time. Queuing this process's request sessions on a Python
    # lock wakes the next writer at once, where SQLite's busy handler sleep-polls (tens of ms
    # of tail latency). Other processes still meet the file lock and its busy timeout.
    writer_lock = threading.Lock()

    def release(info: dict[str, Any]) -> None:
        if info.pop(_HOLDS_WRITER_LOCK, False):
            writer_lock.release()

    @event.listens_for(engine, "connect")
    def _on_connect(dbapi_connection: Any, _record: Any) -> None:
        # pysqlite's own transaction handling defers BEGIN; we issue BEGIN ourselves.
        dbapi_connection.isolation_level = None
        cursor = dbapi_connection.cursor()
        cursor.execute("PRAGMA journal_mode=WAL")
        cursor.execute(f"PRAGMA busy_timeout={SQLITE_BUSY_TIMEOUT_MS}")
        cursor.execute("PRAGMA foreign_keys=ON")
        cursor.execute("PRAGMA synchronous=NORMAL")
        cursor.close()

    @event.listens_for(engine, "begin")
    def _on_begin(connection: Any) -> None:
        options = connection.get_execution_options()
        # Readers (long-poll checks, listings) must not queue behind the write lock.
        if options.get(READONLY_OPTION):
            connection.exec_driver_sql("BEGIN")
            return
        if options.get(SERIALIZED_OPTION) and not connection.info.get(_HOLDS_WRITER_LOCK):
            if not writer_lock.acquire(timeout=SQLITE_BUSY_TIMEOUT_MS / 1000):
                raise TimeoutError("timed out waiting for the SQLite write lock")
            connection.info[_HOLDS_WRITER_LOCK] = True
        try:
            connection.exec_driver_sql("BEGIN IMMEDIATE")
        except BaseException:
            release(connection.info)
            raise

    # A session hands its connection back to the pool right after COMMIT or ROLLBACK.
    @event.listens_for(engine, "checkin")
    def _on_checkin(_dbapi_connection: Any, record: Any) -> None:
        release(record.info)

    @event.listens_for(engine, "invalidate")
    def _on_invalidate(_dbapi_connection: Any, record: Any, _error: Any) -> None:
        release(record.info)


def make_sessionmaker(engine: Engine, readonly: bool = False) -> sessionmaker[Session]:
    bind: Engine
    if readonly:
        bind = engine.execution_options(**{READONLY_OPTION: True})
    elif engine.dialect.name == "sqlite":
        bind = engine.execution_options(**{SERIALIZED_OPTION: True})
    else:
        bind = engine
    return sessionmaker(bind=bind, expire_on_commit=False, autoflush=False)
