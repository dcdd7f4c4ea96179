"""One retrain at a time across every process on the database.

PostgreSQL: a session-level advisory lock (``pg_try_advisory_lock``) on a dedicated
connection. SQLite: an exclusive ``flock`` on a file beside the database. Both are released
by the operating system or the server when the holder dies, so a killed retrain never leaves
the lock behind.
"""

from __future__ import annotations

import fcntl
import os
import threading
from pathlib import Path
from types import TracebackType
from typing import IO

from sqlalchemy import Connection, Engine, text
from sqlalchemy.engine import make_url

RETRAIN_ADVISORY_LOCK = 0x6F7A6D69  # "ozmi"

# Threads of one process share a file descriptor table: flock would not exclude them.
_PROCESS_LOCK = threading.Lock()


class RetrainLock:
    """Non-blocking, cross-process mutual exclusion; ``acquire()`` returns False when busy."""

    def __init__(self, engine: Engine) -> None:
        self.engine = engine
        self._connection: Connection | None = None
        self._file: IO[bytes] | None = None
        self._held_process_lock = False

    @staticmethod
    def lock_path(database_url: str) -> Path:
        database = make_url(database_url).database or "ozmimic-memory"
        return Path(f"{database}.retrain.lock")

    def acquire(self) -> bool:
        if not _PROCESS_LOCK.acquire(blocking=False):
            return False
        self._held_process_lock = True
        try:
            got = self._acquire_database_lock()
        except BaseException:
            self._release_process_lock()
            raise
        if not got:
            self._release_process_lock()
        return got

    def _acquire_database_lock(self) -> bool:
        if self.engine.dialect.name == "postgresql":
            connection = self.engine.connect()
            got = bool(
                connection.scalar(
                    text("SELECT pg_try_advisory_lock(:key)"), {"key": RETRAIN_ADVISORY_LOCK}
                )
            )
            connection.commit()
            if got:
                self._connection = connection
            else:
                connection.close()
            return got
        path = self.lock_path(self.engine.url.render_as_string(hide_password=False))
        path.parent.mkdir(parents=True, exist_ok=True)
        handle = path.open("ab")
        try:
            fcntl.flock(handle.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            handle.close()
            return False
        handle.write(f"{os.getpid()}\n".encode())
        handle.flush()
        self._file = handle
        return True

    def release(self) -> None:
        try:
            if self._connection is not None:
                connection, self._connection = self._connection, None
                try:
                    connection.execute(
                        text("SELECT pg_advisory_unlock(:key)"), {"key": RETRAIN_ADVISORY_LOCK}
                    )
                    connection.commit()
                finally:
                    # Closing returns the connection to the pool; the unlock above matters
                    # because a pooled connection keeps its session (and session locks).
                    connection.close()
            if self._file is not None:
                handle, self._file = self._file, None
                fcntl.flock(handle.fileno(), fcntl.LOCK_UN)
                handle.close()
        finally:
            self._release_process_lock()

    def _release_process_lock(self) -> None:
        if self._held_process_lock:
            self._held_process_lock = False
            _PROCESS_LOCK.release()

    def __enter__(self) -> bool:
        return self.acquire()

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        traceback: TracebackType | None,
    ) -> None:
        self.release()
