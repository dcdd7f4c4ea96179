"""SQLite WAL checkpoints in a background thread instead of inside a turn's commit.

By default the commit that pushes the WAL past 1000 pages also copies it into the database
file and syncs it, so every few hundred turns one robot waits tens of milliseconds. The
serving process turns automatic checkpoints off for its connections and runs a PASSIVE
checkpoint (it never blocks readers or writers) on a timer here.
"""

from __future__ import annotations

import logging
import threading

from sqlalchemy import Engine

log = logging.getLogger("ozmimic.db")


class WalCheckpointer:
    def __init__(self, engine: Engine, interval_seconds: float = 1.0) -> None:
        self.engine = engine
        self.interval = interval_seconds
        self._stop = threading.Event()
        self._thread = threading.Thread(
            target=self._loop, name="ozmimic-wal-checkpoint", daemon=True
        )

    def start(self) -> WalCheckpointer:
        self._thread.start()
        return self

    def checkpoint(self) -> None:
        # The DBAPI connection directly: SQLAlchemy would open a transaction around it
        # (and on our engines a write transaction), inside which SQLite cannot checkpoint.
        connection = self.engine.raw_connection()
        try:
            connection.driver_connection.execute("PRAGMA wal_checkpoint(PASSIVE)")  # type: ignore[union-attr]
        finally:
            connection.close()

    def _loop(self) -> None:
        while not self._stop.wait(self.interval):
            try:
                self.checkpoint()
            except Exception:  # a busy database now and then must not end the thread
                log.warning("WAL checkpoint failed; retrying", exc_info=True)

    def stop(self) -> None:
        self._stop.set()
        self._thread.join(timeout=5)
        try:
            self.checkpoint()
        except Exception:
            log.warning("final WAL checkpoint failed", exc_info=True)
