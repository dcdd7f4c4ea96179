"""`ozmimic db …`: the schema (migrations) and backups."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from ozmimic.cli.common import console, load_settings

app = typer.Typer(help="Database schema and backups.", no_args_is_help=True)


@app.command("upgrade")
def db_upgrade() -> None:
    """Apply every migration (alembic upgrade head) to OZMIMIC_DATABASE_URL."""
    from ozmimic.db.migrate import upgrade

    settings = load_settings()
    upgrade(settings.database_url)
    console.print(f"database at head: {settings.database_url}")


@app.command("backup")
def db_backup(
    path: Annotated[Path, typer.Argument(help="File to write (replaced atomically).")],
) -> None:
    """Copy the database to PATH while it serves (SQLite online backup, or pg_dump -Fc)."""
    from ozmimic.ops.backup import BackupError, backup

    settings = load_settings()
    try:
        result = backup(settings.database_url, path)
    except BackupError as error:
        console.print(f"[red]backup failed:[/red] {error}")
        raise typer.Exit(1) from error
    console.print(f"{result.kind} backup written to {result.path} ({result.bytes} bytes)")


@app.command("restore")
def db_restore(
    path: Annotated[Path, typer.Argument(help="A file written by `ozmimic db backup`.")],
    yes: Annotated[bool, typer.Option("--yes", help="Do not ask; replace the data.")] = False,
) -> None:
    """Replace the database's contents with a backup. Stop every server first."""
    from ozmimic.ops.backup import BackupError, restore

    settings = load_settings()
    if not yes and not typer.confirm(f"replace every row of {settings.database_url}?"):
        raise typer.Exit(1)
    try:
        result = restore(settings.database_url, path)
    except BackupError as error:
        console.print(f"[red]restore failed:[/red] {error}")
        raise typer.Exit(1) from error
    console.print(f"restored {result.kind} backup {result.path}")
