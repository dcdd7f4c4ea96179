"""Engine construction: SQLite gets WAL, a busy timeout, foreign keys and a writer gate;
PostgreSQL a pool."""

from __future__ import annotations

import contextlib
import contextvars
import json
import logging
import sqlite3
import threading
import time
from collections import deque
from collections.abc import Callable, Iterator
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

import orjson
from sqlalchemy import Engine, create_engine, event
from sqlalchemy.dialects.sqlite import DATETIME as SQLITE_DATETIME
from sqlalchemy.engine import make_url
from sqlalchemy.exc import OperationalError
from sqlalchemy.orm import Session, sessionmaker
from sqlalchemy.sql import sqltypes

log = logging.getLogger("ozmimic")

SQLITE_BUSY_TIMEOUT_MS = 10_000
READONLY_OPTION = "ozmimic_readonly"


class WriterBusy(Exception):
    """A write transaction that may not wait found the write lock taken; nothing was done.

    ``gate``: this process's gate, when another write of this process holds it (wait for
    it with ``gate.when_open``); None when another process holds SQLite's lock.
    """

    def __init__(self, message: str, gate: SqliteWriterGate | None) -> None:
        super().__init__(message)
        self.gate = gate


_NO_WAIT: contextvars.ContextVar[bool] = contextvars.ContextVar("ozmimic_no_wait", default=False)


@contextlib.contextmanager
def writes_without_waiting() -> Iterator[None]:
    """SQLite write transactions begun inside take the write lock only if it is free at
    once, and raise ``WriterBusy`` otherwise: for callers on the event loop, which must
    never sleep on a lock."""
    token = _NO_WAIT.set(True)
    try:
        yield
    finally:
        _NO_WAIT.reset(token)


def _prepare_sqlite_file(url: str) -> None:
    database = make_url(url).database
    if database and database != ":memory:":
        Path(database).parent.mkdir(parents=True, exist_ok=True)


_ORJSON_OPTIONS = orjson.OPT_NON_STR_KEYS | orjson.OPT_SERIALIZE_NUMPY


def json_dumps(value: Any) -> str:
    """JSON columns' serializer: orjson, several times faster than the standard library on
    the beliefs, marginals and suggestions every turn stores. What orjson refuses (integers
    beyond 64 bits, lone surrogates a client may send in metadata) goes through ``json``,
    so nothing is refused that was stored before. NaN is stored as null. Reading stays with
    ``json.loads``, which reads back exactly what either wrote (orjson would turn integers
    beyond 64 bits into floats)."""
    try:
        return orjson.dumps(value, option=_ORJSON_OPTIONS).decode()
    except orjson.JSONEncodeError:
        return json.dumps(value)


def make_engine(url: str, *, background_checkpoints: bool = False, **kwargs: Any) -> Engine:
    """``background_checkpoints``: SQLite commits never checkpoint the WAL; the caller runs a
    ``WalCheckpointer`` (the serving process does)."""
    kwargs.setdefault("json_serializer", json_dumps)
    if url.startswith("sqlite"):
        _prepare_sqlite_file(url)
        # SQLite connections are cheap; enough of them that requests never queue for one.
        kwargs.setdefault("pool_size", 20)
        kwargs.setdefault("max_overflow", 80)
        # Last in, first out: the writer gets back the connection it just committed on,
        # whose page cache is still valid; in rotation, every connection would find the
        # others' writes in the WAL and read its pages again.
        kwargs.setdefault("pool_use_lifo", True)
        engine = create_engine(
            url,
            connect_args={"check_same_thread": False, "timeout": SQLITE_BUSY_TIMEOUT_MS / 1000},
            **kwargs,
        )
        _configure_sqlite(engine, background_checkpoints)
        return engine
    kwargs.setdefault("pool_size", 10)
    kwargs.setdefault("max_overflow", 30)
    kwargs.setdefault("pool_pre_ping", True)
    return create_engine(url, **kwargs)


def is_sqlite(engine: Engine) -> bool:
    return engine.dialect.name == "sqlite"


class SqliteWriterGate:
    """One write transaction at a time in this process, handed over without polling.

    SQLite admits one writer; a second ``BEGIN IMMEDIATE`` waits in SQLite's busy handler,
    which sleep-polls, so under load the lock sits idle between holders. Threads queued on
    this gate are woken the moment the holder commits. The gate is held from ``BEGIN
    IMMEDIATE`` to the end of the DBAPI commit or rollback, in whatever thread ends it.
    Other processes on the same file still meet SQLite's own lock and busy timeout.

    Waiting threads are served first come, first served, and a writer that may not wait
    (the event loop's) is refused while one is queued: with a plain lock, the loop, which
    holds the GIL when a holder commits, took the gate again before the woken thread ran,
    so a burst of observations kept the deadline worker out for a whole burst (a
    supervised proposal reaching its robot 200 ms late).
    """

    def __init__(self, timeout_seconds: float) -> None:
        self.timeout_seconds = timeout_seconds
        self._state = threading.Condition()
        self._holder: Any = None
        self._queue: deque[object] = deque()  # one ticket per waiting thread, in order
        self._opened_callbacks: list[Callable[[], object]] = []

    @property
    def waiting(self) -> int:
        """Threads queued for the gate."""
        return len(self._queue)

    def acquire(self, dbapi_connection: Any, *, wait: bool = True) -> None:
        with self._state:
            if self._holder is None and not self._queue:
                self._holder = dbapi_connection
                return
            if not wait:
                raise WriterBusy("another write transaction of this process is running", self)
            ticket = object()
            self._queue.append(ticket)
            served = False
            try:
                served = self._wait_for_turn(ticket)
            finally:
                if served:
                    self._queue.popleft()
                    self._holder = dbapi_connection
                else:
                    self._queue.remove(ticket)
                    self._state.notify_all()  # the next in line may go now
                    opened = self._holder is None and not self._queue
                    callbacks = self._take_callbacks() if opened else []
        if not served:
            self._run(callbacks)
            raise OperationalError(
                "BEGIN IMMEDIATE", None, Exception("database is locked (writer gate timeout)")
            )

    def _wait_for_turn(self, ticket: object) -> bool:
        """Wait (holding ``_state``) until ``ticket`` is first and the gate free."""
        deadline = time.monotonic() + self.timeout_seconds
        while self._holder is not None or self._queue[0] is not ticket:
            remaining = deadline - time.monotonic()
            if remaining <= 0:
                return False
            self._state.wait(remaining)
        return True

    def _take_callbacks(self) -> list[Callable[[], object]]:
        callbacks, self._opened_callbacks = self._opened_callbacks, []
        return callbacks

    @staticmethod
    def _run(callbacks: list[Callable[[], object]]) -> None:
        for callback in callbacks:
            try:
                callback()
            except Exception:  # a waiter's trouble must not fail this commit
                log.exception("a writer-gate waiter failed")

    def release(self, connection: Any) -> None:
        # The dialect is handed the pool's proxy, pool events the DBAPI connection itself.
        dbapi_connection = getattr(connection, "dbapi_connection", connection)
        with self._state:
            if self._holder is None or self._holder is not dbapi_connection:
                return
            self._holder = None
            self._state.notify_all()
            callbacks = self._take_callbacks()
        self._run(callbacks)

    def when_open(self, callback: Callable[[], object]) -> None:
        """Call ``callback`` once the gate may be open to a writer that does not wait: now,
        or from the thread that next releases it."""
        with self._state:
            if self._holder is not None or self._queue:
                self._opened_callbacks.append(callback)
                return
        callback()


class UtcSqliteDateTime(SQLITE_DATETIME):
    """SQLite's DATETIME, made to keep the zone that SQLite's text storage drops.

    Every timestamp column is ``timezone=True`` and written in UTC, but SQLite stores the
    text without its offset, so reads came back naive: through the ORM a load hook put the
    zone back (``db.base``), Core reads (the workbench's listings, the turn loop) did not,
    and the API answered "…T12:55:42.587770", not RFC 3339. Done here, at the type, every
    read gets UTC, ORM or Core alike; and a bound time in another zone (a filter such as
    ``created_from=…+02:00``) is converted to UTC instead of losing its offset.
    """

    def bind_processor(self, dialect: Any) -> Any:
        store = super().bind_processor(dialect)
        assert store is not None

        def process(value: Any) -> Any:
            if isinstance(value, datetime) and value.tzinfo is not None:
                value = value.astimezone(UTC)
            return store(value)

        return process

    def result_processor(self, dialect: Any, coltype: object) -> Any:
        parse = super().result_processor(dialect, coltype)

        def process(value: Any) -> Any:
            moment = parse(value) if parse is not None else value
            if isinstance(moment, datetime) and moment.tzinfo is None:
                return moment.replace(tzinfo=UTC)
            return moment

        return process


def _configure_sqlite(engine: Engine, background_checkpoints: bool) -> None:
    gate = SqliteWriterGate(SQLITE_BUSY_TIMEOUT_MS / 1000)
    # This engine's dialect only (before its first statement): every DateTime is read aware.
    dialect_types: Any = engine.dialect
    dialect_types.colspecs = {**dialect_types.colspecs, sqltypes.DateTime: UtcSqliteDateTime}

    @event.listens_for(engine, "connect")
    def _on_connect(dbapi_connection: Any, _record: Any) -> None:
        # pysqlite's own transaction handling defers BEGIN; we issue BEGIN ourselves.
        dbapi_connection.isolation_level = None
        cursor = dbapi_connection.cursor()
        cursor.execute("PRAGMA journal_mode=WAL")
        cursor.execute(f"PRAGMA busy_timeout={SQLITE_BUSY_TIMEOUT_MS}")
        cursor.execute("PRAGMA foreign_keys=ON")
        cursor.execute("PRAGMA synchronous=NORMAL")
        if background_checkpoints:
            cursor.execute("PRAGMA wal_autocheckpoint=0")
        cursor.close()

    @event.listens_for(engine, "begin")
    def _on_begin(connection: Any) -> None:
        # Writers take the lock up front (no deadlock-prone read-to-write upgrade); readers
        # (long-poll checks, listings) use a plain BEGIN and never wait for writers (WAL).
        if connection.get_execution_options().get(READONLY_OPTION):
            connection.exec_driver_sql("BEGIN")
            return
        dbapi_connection = connection.connection.dbapi_connection
        wait = not _NO_WAIT.get()
        gate.acquire(dbapi_connection, wait=wait)
        try:
            if wait:
                connection.exec_driver_sql("BEGIN IMMEDIATE")
            else:
                _begin_immediate_or_busy(dbapi_connection)
        except BaseException:
            gate.release(dbapi_connection)
            raise

    # The gate opens after the DBAPI commit/rollback itself (the commit/rollback events
    # fire before it), and whenever a connection is checked in or thrown away, so an
    # error path can never leave it shut.
    dialect: Any = engine.dialect
    do_commit, do_rollback = dialect.do_commit, dialect.do_rollback

    def commit_then_open(dbapi_connection: Any) -> None:
        try:
            do_commit(dbapi_connection)
        finally:
            gate.release(dbapi_connection)

    def rollback_then_open(dbapi_connection: Any) -> None:
        try:
            do_rollback(dbapi_connection)
        finally:
            gate.release(dbapi_connection)

    dialect.do_commit, dialect.do_rollback = commit_then_open, rollback_then_open

    @event.listens_for(engine, "checkin")
    def _on_checkin(dbapi_connection: Any, _record: Any) -> None:
        gate.release(dbapi_connection)

    @event.listens_for(engine, "invalidate")
    def _on_invalidate(dbapi_connection: Any, _record: Any, _exception: Any) -> None:
        gate.release(dbapi_connection)


def _begin_immediate_or_busy(dbapi_connection: Any) -> None:
    # Another process (a CLI command, another server on the file) may hold SQLite's lock:
    # rather than sleep in the busy handler, tell the caller.
    dbapi_connection.execute("PRAGMA busy_timeout=0")
    try:
        dbapi_connection.execute("BEGIN IMMEDIATE")
    except sqlite3.OperationalError as error:
        if error.sqlite_errorcode in (sqlite3.SQLITE_BUSY, sqlite3.SQLITE_LOCKED):
            raise WriterBusy("another process holds the SQLite write lock", None) from error
        raise
    finally:
        dbapi_connection.execute(f"PRAGMA busy_timeout={SQLITE_BUSY_TIMEOUT_MS}")


def make_sessionmaker(engine: Engine, readonly: bool = False) -> sessionmaker[Session]:
    bind = engine.execution_options(**{READONLY_OPTION: True}) if readonly else engine
    return sessionmaker(bind=bind, expire_on_commit=False, autoflush=False)


def psycopg_conninfo(database_url: str) -> str:
    """``postgresql+psycopg://…`` (SQLAlchemy) → ``postgresql://…`` (libpq)."""
    return make_url(database_url).set(drivername="postgresql").render_as_string(hide_password=False)
