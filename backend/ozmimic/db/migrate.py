"""Run Alembic from any working directory (the CLI, the app's start-up, the tests)."""

from __future__ import annotations

import os
from pathlib import Path

from alembic import command
from alembic.config import Config


def project_root() -> Path:
    override = os.environ.get("OZMIMIC_PROJECT_ROOT")
    if override:
        return Path(override)
    # backend/ozmimic/db/migrate.py -> the repository root holds alembic.ini and migrations/.
    return Path(__file__).resolve().parents[3]


def alembic_config(database_url: str) -> Config:
    root = project_root()
    config = Config(str(root / "alembic.ini"))
    config.set_main_option("script_location", str(root / "migrations"))
    config.set_main_option("sqlalchemy.url", database_url.replace("%", "%%"))
    config.attributes["configure_logging"] = False
    return config


def upgrade(database_url: str, revision: str = "head") -> None:
    command.upgrade(alembic_config(database_url), revision)
