"""What every command shares: the console, settings, a migrated session or runtime."""

from __future__ import annotations

import sys
from collections.abc import Iterator
from contextlib import contextmanager
from typing import TYPE_CHECKING

import typer
from rich.console import Console
from rich.table import Table
from sqlalchemy.orm import Session

from ozmimic.settings import Settings

if TYPE_CHECKING:
    from ozmimic.app.runtime import Runtime

console = Console(stderr=True)


def print_table(table: Table) -> None:
    # Piped (a script, grep) rich would wrap cells at 80 columns; one row per line instead.
    out = Console() if sys.stdout.isatty() else Console(width=240)
    out.print(table)


def load_settings() -> Settings:
    try:
        return Settings()
    except ValueError as error:
        console.print(f"[red]configuration error:[/red] {error}")
        raise typer.Exit(2) from error


@contextmanager
def migrated_session(settings: Settings) -> Iterator[Session]:
    """A committed-on-success session on a migrated database."""
    from ozmimic.db import make_engine, make_sessionmaker
    from ozmimic.db.migrate import upgrade

    upgrade(settings.database_url)
    engine = make_engine(settings.database_url)
    try:
        with make_sessionmaker(engine).begin() as session:
            yield session
    finally:
        engine.dispose()


@contextmanager
def migrated_runtime() -> Iterator[Runtime]:
    from ozmimic.app import build_runtime
    from ozmimic.db.migrate import upgrade
    from ozmimic.registry.service import ensure_handcrafted_model

    settings = load_settings()
    upgrade(settings.database_url)
    runtime = build_runtime(settings)
    with runtime.sessionmaker.begin() as session:
        ensure_handcrafted_model(session, runtime.domain)
    try:
        yield runtime
    finally:
        runtime.engine.dispose()
