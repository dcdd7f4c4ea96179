"""`ozmimic db backup/restore`: SQLite through the online backup API, PostgreSQL through
pg_dump/pg_restore. Both are safe while the server is serving (backup) and exact (restore
gives back every row, sequence and schema version the backup saw)."""

from __future__ import annotations

import os
import shutil
import sqlite3
import subprocess
from dataclasses import dataclass
from pathlib import Path

from sqlalchemy.engine import URL, make_url

POSTGRES_TOOL_DIRS = ("/usr/lib/postgresql/15/bin", "/usr/lib/postgresql/16/bin")


class BackupError(RuntimeError):
    """A backup or restore could not be done; the message says why and what to do."""


@dataclass(frozen=True)
class BackupResult:
    path: Path
    bytes: int
    kind: str  # "sqlite" | "postgresql"


def _sqlite_path(url: URL) -> Path:
    if not url.database or url.database == ":memory:":
        raise BackupError("an in-memory SQLite database cannot be backed up")
    return Path(url.database)


def _pg_tool(name: str) -> str:
    found = shutil.which(name)
    if found:
        return found
    for directory in POSTGRES_TOOL_DIRS:
        candidate = Path(directory) / name
        if candidate.is_file():
            return str(candidate)
    raise BackupError(f"{name} not found; install the PostgreSQL client tools")


def _libpq(url: URL) -> tuple[str, dict[str, str]]:
    """A libpq connection string without the password (it goes in PGPASSWORD, not argv)."""
    env = dict(os.environ)
    if url.password:
        env["PGPASSWORD"] = str(url.password)
    plain = url.set(drivername="postgresql", password=None)
    return plain.render_as_string(hide_password=False), env


def _run(command: list[str], env: dict[str, str]) -> None:
    completed = subprocess.run(command, env=env, capture_output=True, text=True, check=False)
    if completed.returncode != 0:
        raise BackupError(f"{Path(command[0]).name} failed: {completed.stderr.strip()}")


def _sqlite_copy(source: Path, destination: Path) -> None:
    # The backup API copies a consistent snapshot page by page while writers continue (WAL).
    with sqlite3.connect(source) as src, sqlite3.connect(destination) as dst:
        src.backup(dst)
    check = sqlite3.connect(destination)
    try:
        # Restored files must not stay in WAL mode pointing at a -wal file that is not there.
        check.execute("PRAGMA journal_mode=DELETE")
        result = check.execute("PRAGMA integrity_check").fetchone()
    finally:
        check.close()
    if not result or result[0] != "ok":
        raise BackupError(f"integrity check of {destination} failed: {result}")


def backup(database_url: str, path: Path) -> BackupResult:
    """Write a consistent copy of the database to ``path`` (replaced atomically)."""
    url = make_url(database_url)
    path = path.expanduser().resolve()
    path.parent.mkdir(parents=True, exist_ok=True)
    partial = path.with_name(path.name + ".partial")
    partial.unlink(missing_ok=True)
    try:
        if url.get_backend_name() == "sqlite":
            source = _sqlite_path(url)
            if not source.is_file():
                raise BackupError(f"no SQLite database at {source}")
            _sqlite_copy(source, partial)
            kind = "sqlite"
        elif url.get_backend_name() == "postgresql":
            dsn, env = _libpq(url)
            _run([_pg_tool("pg_dump"), "--format=custom", f"--file={partial}", dsn], env)
            kind = "postgresql"
        else:
            raise BackupError(f"cannot back up a {url.get_backend_name()} database")
        partial.replace(path)
    finally:
        partial.unlink(missing_ok=True)
    return BackupResult(path, path.stat().st_size, kind)


def _looks_like_sqlite(path: Path) -> bool:
    with path.open("rb") as handle:
        return handle.read(16) == b"SQLite format 3\x00"


def restore(database_url: str, path: Path) -> BackupResult:
    """Replace the database's contents with the backup at ``path``. Stop the servers first."""
    url = make_url(database_url)
    path = path.expanduser().resolve()
    if not path.is_file():
        raise BackupError(f"no backup file at {path}")
    if url.get_backend_name() == "sqlite":
        if not _looks_like_sqlite(path):
            raise BackupError(f"{path} is not a SQLite backup")
        target = _sqlite_path(url)
        target.parent.mkdir(parents=True, exist_ok=True)
        staged = target.with_name(target.name + ".restoring")
        staged.unlink(missing_ok=True)
        _sqlite_copy(path, staged)
        # Stale WAL/SHM files of the old database would be replayed over the restored one.
        for suffix in ("-wal", "-shm"):
            Path(str(target) + suffix).unlink(missing_ok=True)
        staged.replace(target)
        return BackupResult(path, path.stat().st_size, "sqlite")
    if url.get_backend_name() == "postgresql":
        if _looks_like_sqlite(path):
            raise BackupError(f"{path} is a SQLite backup, not a pg_dump archive")
        dsn, env = _libpq(url)
        _run(
            [
                _pg_tool("pg_restore"),
                "--clean",
                "--if-exists",
                "--no-owner",
                "--single-transaction",
                "--exit-on-error",
                f"--dbname={dsn}",
                str(path),
            ],
            env,
        )
        return BackupResult(path, path.stat().st_size, "postgresql")
    raise BackupError(f"cannot restore a {url.get_backend_name()} database")
