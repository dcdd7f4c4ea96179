"""Alembic environment: the URL comes from the caller's config or OZMIMIC_DATABASE_URL."""

from __future__ import annotations

from logging.config import fileConfig

from alembic import context
from sqlalchemy import Connection

import ozmimic.orm  # noqa: F401  (registers every table on Base.metadata)
from ozmimic.db.advisory import MIGRATE_LOCK, lock_until_commit
from ozmimic.db.base import Base
from ozmimic.db.engine import make_engine
from ozmimic.settings import Settings

config = context.config
if config.config_file_name is not None and config.attributes.get("configure_logging", True):
    fileConfig(config.config_file_name, disable_existing_loggers=False)

target_metadata = Base.metadata


def _database_url() -> str:
    url = context.get_x_argument(as_dictionary=True).get("url") or config.get_main_option(
        "sqlalchemy.url"
    )
    return url or Settings().database_url


def _configure(connection: Connection) -> None:
    sqlite = connection.dialect.name == "sqlite"
    context.configure(
        connection=connection,
        target_metadata=target_metadata,
        render_as_batch=sqlite,
        compare_type=True,
        # Alembic would commit after every revision on SQLite, and a replica starting at the
        # same moment could slip in between and run a revision twice. Our SQLite engine
        # issues BEGIN itself (BEGIN IMMEDIATE for writers), so DDL is transactional there:
        # one transaction for the whole upgrade, and the others wait for its write lock.
        transactional_ddl=True if sqlite else None,
    )


def run_migrations_offline() -> None:
    context.configure(url=_database_url(), target_metadata=target_metadata, literal_binds=True)
    with context.begin_transaction():
        context.run_migrations()


def run_migrations_online() -> None:
    connection = config.attributes.get("connection")
    if connection is not None:
        _configure(connection)
        with context.begin_transaction():
            context.run_migrations()
        return
    engine = make_engine(_database_url())
    with engine.connect() as connection:
        _configure(connection)
        with context.begin_transaction():
            # Replicas starting together: the later ones wait here, then find head applied.
            lock_until_commit(connection, MIGRATE_LOCK)
            context.run_migrations()
    engine.dispose()


if context.is_offline_mode():
    run_migrations_offline()
else:
    run_migrations_online()
