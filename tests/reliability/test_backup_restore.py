"""`ozmimic db backup/restore` round-trip exactly, on SQLite (while serving) and PostgreSQL."""

from __future__ import annotations

import os
import subprocess
import sys
import threading
from pathlib import Path

import pytest
from sqlalchemy import delete
from tests.fixtures.database import postgres_database
from tests.fixtures.live_server import LiveServer
from tests.reliability.tables import snapshot, turn_counts

from ozmimic.client import RobotClient, WizardClient
from ozmimic.db import make_engine, make_sessionmaker
from ozmimic.orm import Turn


def _cli(database_url: str, *args: str) -> subprocess.CompletedProcess[str]:
    env = {**os.environ, "OZMIMIC_DATABASE_URL": database_url, "OZMIMIC_ENV": "test"}
    return subprocess.run(
        [sys.executable, "-m", "ozmimic", "db", *args],
        env=env,
        capture_output=True,
        text=True,
        timeout=120,
        check=False,
    )


def _dialogs(server: LiveServer, count: int, end: bool = True) -> list[int]:
    creds = server.credentials
    ids = []
    with (
        RobotClient(server.url, creds.robot_token) as robot,
        WizardClient(server.url, creds.wizard_token) as wizard,
    ):
        for _ in range(count):
            dialog = robot.open_dialog(creds.robot_name)
            for turn in (1, 2, 3):
                wizard.decide(dialog.id, turn, "present" if turn < 3 else "end")
                robot.observe(dialog.id, turn, user_act="silence", attention=True)
            ids.append(dialog.id)
    return ids


def _damage(database_url: str) -> None:
    engine = make_engine(database_url)
    try:
        with make_sessionmaker(engine).begin() as session:
            session.execute(delete(Turn).where(Turn.turn == 2))
    finally:
        engine.dispose()


def test_sqlite_backup_while_serving_is_consistent_and_restore_is_exact(
    live_server_factory: object, tmp_path: Path
) -> None:
    server: LiveServer = live_server_factory()  # type: ignore[operator]
    _dialogs(server, 3)
    # A backup taken while robots keep writing is a consistent snapshot.
    stop = threading.Event()
    written: list[int] = []

    def keep_writing() -> None:
        while not stop.is_set():
            written.extend(_dialogs(server, 1))

    writer = threading.Thread(target=keep_writing)
    writer.start()
    try:
        busy = _cli(server.database_url, "backup", str(tmp_path / "busy.db"))
    finally:
        stop.set()
        writer.join(60)
    assert busy.returncode == 0, busy.stderr
    copy_url = f"sqlite:///{tmp_path / 'busy.db'}"
    for dialog_id, turns in turn_counts(copy_url).items():
        assert turns == list(range(1, len(turns) + 1)), (dialog_id, turns)
    # Quiet now: back up, damage the live data, restore, compare every row of every table.
    expected = snapshot(server.database_url)
    done = _cli(server.database_url, "backup", str(tmp_path / "quiet.db"))
    assert done.returncode == 0, done.stderr
    server.stop()
    _damage(server.database_url)
    assert snapshot(server.database_url) != expected
    restored = _cli(server.database_url, "restore", "--yes", str(tmp_path / "quiet.db"))
    assert restored.returncode == 0, restored.stderr
    assert snapshot(server.database_url) == expected
    # The restored database serves again, and carries on numbering where it left off.
    server.start()
    more = _dialogs(server, 1)
    assert more[0] > max([*written, 0])


@pytest.mark.postgres
def test_postgres_backup_and_restore_round_trip_exactly(
    live_server_factory: object, tmp_path: Path
) -> None:
    server: LiveServer = live_server_factory("postgres")  # type: ignore[operator]
    _dialogs(server, 3)
    archive = tmp_path / "ozmimic.pgdump"
    expected = snapshot(server.database_url)
    done = _cli(server.database_url, "backup", str(archive))
    assert done.returncode == 0, done.stderr
    assert archive.read_bytes()[:5] == b"PGDMP"
    server.stop()
    _damage(server.database_url)
    assert snapshot(server.database_url) != expected
    restored = _cli(server.database_url, "restore", "--yes", str(archive))
    assert restored.returncode == 0, restored.stderr
    assert snapshot(server.database_url) == expected
    # Into an empty database (a new machine) as well.
    with postgres_database(migrate=False) as empty:
        into_empty = _cli(empty, "restore", "--yes", str(archive))
        assert into_empty.returncode == 0, into_empty.stderr
        assert snapshot(empty) == expected
    server.start()
    assert _dialogs(server, 1)


def test_restore_refuses_a_file_that_is_not_a_backup(tmp_path: Path) -> None:
    junk = tmp_path / "junk.db"
    junk.write_bytes(b"not a database at all")
    url = f"sqlite:///{tmp_path / 'target.db'}"
    result = _cli(url, "restore", "--yes", str(junk))
    assert result.returncode == 1 and "not a SQLite backup" in " ".join(result.stderr.split())
    assert not (tmp_path / "target.db").exists()
