"""Revocations reach every process's bearer cache before its next request.

A revocation (a token revoked; its owner disabled, deleted or given a lower role) empties the
bearer cache of the process that commits it, when it commits. The other processes serving
the same database (replicas, or a server while the CLI revokes) learn of it so:

- PostgreSQL: the revoking transaction sends ``NOTIFY ozmimic_auth``, which PostgreSQL
  delivers at commit to every listening process, whoever committed. Each serving process
  LISTENs in a thread and empties its cache. Between the notification reaching the process
  and that thread reading it, the listening socket is readable: a request that finds it so,
  or finds the listener not connected, looks its token up instead of trusting the cache.
  PostgreSQL forwards a notification a moment after the commit (its listening backend has
  to run first), so a request may still overtake it: a person's token, which must die with
  its owner at once, is therefore never cached on PostgreSQL (``immediate``); a robot's
  token is, and its revocation reaches the other replicas with the notification.
- SQLite (one machine, one file system): after the commit a byte is appended to
  ``<database>.auth-epoch``. A request that would be answered from the cache first compares
  that file's inode, size and mtime (one ``stat``) with what it saw last; on a change the
  cache is emptied. The revoking command returns only after the append, so the next
  request anywhere is looked up.

``OZMIMIC_AUTH_CACHE_SECONDS`` stays the bound for what this cannot see: a revocation
written straight into the database by something else.
"""

from __future__ import annotations

import logging
import os
import select
import threading
from collections.abc import Callable
from pathlib import Path
from typing import Any

from sqlalchemy import text
from sqlalchemy.engine import URL, make_url
from sqlalchemy.orm import Session

from ozmimic.auth.bearer_cache import BEARER_CACHE
from ozmimic.db.engine import psycopg_conninfo
from ozmimic.db.session import on_commit

log = logging.getLogger("ozmimic.auth")

CHANNEL = "ozmimic_auth"
# The epoch file only grows by a byte per revocation; start it again past this size.
_EPOCH_FILE_MAX_BYTES = 64 * 1024


def epoch_path(url: str | URL) -> Path | None:
    """``<database>.auth-epoch`` beside a SQLite file (None for PostgreSQL, ``:memory:``)."""
    parsed = make_url(url) if isinstance(url, str) else url
    if not parsed.drivername.startswith("sqlite"):
        return None
    database = parsed.database
    if not database or database == ":memory:" or database.startswith("file:"):
        return None
    return Path(f"{database}.auth-epoch")


def bump_epoch(path: Path) -> None:
    """Tell the other processes on this SQLite file that a revocation was committed."""
    try:
        if path.exists() and path.stat().st_size >= _EPOCH_FILE_MAX_BYTES:
            # A new file (new inode): a reader comparing (inode, size) still sees a change.
            partial = path.with_name(path.name + ".partial")
            partial.write_bytes(b".")
            os.replace(partial, path)
            return
        # O_APPEND writes are atomic between processes; the size grows on every revocation.
        with path.open("ab") as epoch:
            epoch.write(b".")
    except OSError:
        log.warning(
            "could not mark a revocation in %s; other processes follow within the "
            "auth cache's seconds",
            path,
            exc_info=True,
        )


def announce_revocation(session: Session) -> None:
    """Call in the revoking transaction: every process's cache forgets its tokens at commit."""
    on_commit(session, BEARER_CACHE.clear)
    bind = session.get_bind()
    if bind.dialect.name == "postgresql":
        # Transactional: delivered at commit, never for a revocation rolled back.
        session.execute(text("SELECT pg_notify(:channel, '')"), {"channel": CHANNEL})
        return
    path = epoch_path(bind.engine.url)
    if path is not None:
        on_commit(session, lambda: bump_epoch(path))


class RevocationWatch:
    """What a serving process asks before it trusts its bearer cache (no revocation watch:
    a database no other process can open, SQLite in memory)."""

    # True: a revocation committed by another process is seen by this one's next request.
    # PostgreSQL's notification arrives a moment after the commit, so there a person's
    # token is not cached at all (auth.deps); robot tokens are, and follow the notification.
    immediate = True

    def start(self) -> None:
        """Begin watching (a thread on PostgreSQL)."""

    def stop(self) -> None:
        """Stop watching."""

    def cache_usable(self) -> bool:
        """False: look this request's token up (the cache may hold a revoked one)."""
        return True


class EpochFileWatch(RevocationWatch):
    """SQLite: a change of ``<database>.auth-epoch`` since the last look empties the cache."""

    def __init__(self, path: Path, on_revoked: Callable[[], None] = BEARER_CACHE.clear) -> None:
        self.path = path
        self.on_revoked = on_revoked
        self._seen = self._stamp()

    def _stamp(self) -> tuple[int, int, int] | None:
        try:
            stat = os.stat(self.path)
        except OSError:
            return None
        return stat.st_ino, stat.st_size, stat.st_mtime_ns

    def cache_usable(self) -> bool:
        stamp = self._stamp()
        if stamp != self._seen:
            self._seen = stamp
            self.on_revoked()
        return True


class PostgresRevocationListener(RevocationWatch):
    """PostgreSQL: LISTEN ozmimic_auth in a thread; each notification empties the cache."""

    immediate = False

    def __init__(
        self, database_url: str, on_revoked: Callable[[], None] = BEARER_CACHE.clear
    ) -> None:
        self.conninfo = psycopg_conninfo(database_url)
        self.on_revoked = on_revoked
        # The listening socket while LISTEN is in effect, else -1 (then nothing is cached).
        self._fd = -1
        self._reading = False
        self._stop = threading.Event()
        self._listening = threading.Event()
        self._thread: threading.Thread | None = None

    def start(self, timeout: float = 5.0) -> None:
        self._thread = threading.Thread(
            target=self._listen_loop, name="ozmimic-auth-revocations", daemon=True
        )
        self._thread.start()
        self._listening.wait(timeout)

    def stop(self) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=3.0)
        self._fd = -1

    def cache_usable(self) -> bool:
        fd = self._fd
        if fd < 0 or self._reading:
            return False
        try:
            readable, _, _ = select.select([fd], [], [], 0)
        except (OSError, ValueError):  # closed under our feet by a reconnect
            return False
        return not readable

    def _listen_loop(self) -> None:
        import psycopg

        while not self._stop.is_set():
            try:
                with psycopg.connect(self.conninfo, autocommit=True) as connection:
                    connection.execute(f"LISTEN {CHANNEL}")
                    self._drain(connection.pgconn)
                    self._fd = connection.fileno()
                    self._listening.set()
                    while not self._stop.is_set():
                        readable, _, _ = select.select([self._fd], [], [], 0.25)
                        if readable:
                            self._drain(connection.pgconn)
            except (psycopg.Error, OSError) as error:
                self._fd = -1
                if self._stop.is_set():
                    break
                log.warning("auth revocations: LISTEN connection lost (%s); reconnecting", error)
                self._stop.wait(0.5)
        self._fd = -1

    def _drain(self, pgconn: Any) -> None:
        """Read what arrived and empty the cache. ``_reading`` covers the moment between the
        bytes leaving the socket (no longer readable) and the cache being emptied."""
        self._reading = True
        try:
            pgconn.consume_input()
            while pgconn.notifies() is not None:
                pass
            # Also right after (re)connecting: whatever was revoked while not listening.
            self.on_revoked()
        finally:
            self._reading = False


def watch_for(database_url: str, **kwargs: Any) -> RevocationWatch:
    """The watch a serving process on ``database_url`` needs."""
    if make_url(database_url).get_backend_name() == "postgresql":
        return PostgresRevocationListener(database_url, **kwargs)
    path = epoch_path(database_url)
    return EpochFileWatch(path, **kwargs) if path is not None else RevocationWatch()
