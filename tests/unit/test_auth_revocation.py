"""How a revocation committed by one process reaches another's bearer cache."""

from __future__ import annotations

import threading
from pathlib import Path

import pytest
from tests.fixtures.database import postgres_database

from ozmimic.auth.revocation import (
    EpochFileWatch,
    PostgresRevocationListener,
    RevocationWatch,
    announce_revocation,
    bump_epoch,
    epoch_path,
    watch_for,
)
from ozmimic.db import make_engine, make_sessionmaker


def test_the_epoch_file_sits_beside_a_sqlite_file_only() -> None:
    assert epoch_path("sqlite:////data/oz.db") == Path("/data/oz.db.auth-epoch")
    assert epoch_path("sqlite:///:memory:") is None
    assert epoch_path("postgresql+psycopg://u@h/db") is None
    assert type(watch_for("sqlite:///:memory:")) is RevocationWatch


def test_every_bump_is_seen_once_even_when_the_file_starts_again(tmp_path: Path) -> None:
    path = tmp_path / "oz.db.auth-epoch"
    seen: list[int] = []
    watch = EpochFileWatch(path, on_revoked=lambda: seen.append(1))
    assert watch.cache_usable() and seen == []  # no file yet, nothing revoked
    bump_epoch(path)
    assert watch.cache_usable() and len(seen) == 1
    assert watch.cache_usable() and len(seen) == 1  # seen once
    # Two bumps within one clock tick still change the size.
    bump_epoch(path)
    bump_epoch(path)
    watch.cache_usable()
    assert len(seen) == 2
    path.write_bytes(b"." * 64 * 1024)  # as big as it gets: the next bump starts anew
    watch.cache_usable()
    bump_epoch(path)
    watch.cache_usable()
    assert len(seen) == 4 and path.stat().st_size == 1


def test_a_committed_revocation_on_sqlite_bumps_the_file_a_rolled_back_one_does_not(
    tmp_path: Path,
) -> None:
    url = f"sqlite:///{tmp_path / 'oz.db'}"
    engine = make_engine(url)
    path = epoch_path(url)
    assert path is not None
    try:
        sessions = make_sessionmaker(engine)
        with sessions() as session:
            announce_revocation(session)
            session.rollback()
        assert not path.exists()
        with sessions.begin() as session:
            announce_revocation(session)
        assert path.stat().st_size == 1
    finally:
        engine.dispose()


@pytest.mark.postgres
def test_the_listener_hears_a_revocation_committed_by_another_connection() -> None:
    with postgres_database(migrate=False) as url:
        heard = threading.Event()
        listener = PostgresRevocationListener(url, on_revoked=heard.set)
        assert not listener.cache_usable()  # not listening: nothing may be trusted
        listener.start()
        engine = make_engine(url)
        try:
            assert heard.wait(10)  # (re)connecting forgets whatever was cached
            heard.clear()
            assert listener.cache_usable()
            sessions = make_sessionmaker(engine)
            with sessions.begin() as session:
                announce_revocation(session)
            assert heard.wait(10)
        finally:
            listener.stop()
            engine.dispose()
        assert not listener.cache_usable()
