"""The schema comes only from Alembic, and it matches the SQLAlchemy models exactly."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest
from alembic.autogenerate import compare_metadata
from alembic.migration import MigrationContext
from sqlalchemy import inspect, text
from tests.fixtures.database import BACKENDS, fresh_database

import ozmimic.orm  # noqa: F401
from ozmimic.db import make_engine
from ozmimic.db.base import Base


def test_upgrade_head_builds_every_table(database_url: str) -> None:
    engine = make_engine(database_url)
    try:
        tables = set(inspect(engine).get_table_names())
    finally:
        engine.dispose()
    assert set(Base.metadata.tables) <= tables
    assert "alembic_version" in tables


def test_models_and_migrations_agree(database_url: str) -> None:
    engine = make_engine(database_url)
    try:
        with engine.connect() as connection:
            context = MigrationContext.configure(connection, opts={"compare_type": True})
            differences = compare_metadata(context, Base.metadata)
    finally:
        engine.dispose()
    assert differences == [], f"models differ from migrations: {differences}"


@pytest.mark.parametrize("backend_name", BACKENDS)
def test_replicas_starting_together_migrate_and_seed_once(
    backend_name: str, tmp_path: Path
) -> None:
    """`docker compose up` starts api1, api2 and the worker at once on an empty database."""
    with fresh_database(backend_name, tmp_path, migrate=False) as url:
        env = {**os.environ, "OZMIMIC_DATABASE_URL": url, "OZMIMIC_ADMIN_PASSWORD": "seeded-once"}
        script = (
            "from ozmimic.app.seed import ensure_admin\n"
            "from ozmimic.cli.common import load_settings, migrated_session\n"
            "with migrated_session(load_settings()) as session:\n"
            "    ensure_admin(session, load_settings())\n"
        )
        replicas = [
            subprocess.Popen([sys.executable, "-c", script], env=env, stderr=subprocess.PIPE)
            for _ in range(3)
        ]
        failures = [p.stderr.read().decode() for p in replicas if p.wait(60) != 0 and p.stderr]
        # The whole traceback: the summary's one-line diff cuts off the cause.
        assert failures == [], "\n\n".join(failure[-4000:] for failure in failures)
        engine = make_engine(url)
        try:
            with engine.connect() as connection:
                admins = connection.execute(text("SELECT username FROM users")).scalars().all()
                heads = connection.execute(text("SELECT version_num FROM alembic_version")).all()
        finally:
            engine.dispose()
        assert admins == ["admin"]
        assert len(heads) == 1
