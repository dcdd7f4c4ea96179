"""`ozmimic token …`: bearer tokens."""

from __future__ import annotations

from typing import Annotated

import typer
from rich.table import Table

from ozmimic.cli.common import console, load_settings, migrated_session, print_table

app = typer.Typer(
    help="Bearer tokens: a robot's, or a person's (acting for them, dying with them).",
    no_args_is_help=True,
)


@app.command("create")
def token_create(
    role: Annotated[
        str | None,
        typer.Option(help="robot | wizard | researcher | admin (default with --user: theirs)."),
    ] = None,
    name: Annotated[
        str | None, typer.Option(help="What the token is for (default with --user: the username).")
    ] = None,
    robot: Annotated[str | None, typer.Option(help="Robot name (role robot only).")] = None,
    user: Annotated[
        str | None,
        typer.Option(
            help="The person the token acts for; it dies with their account or role "
            "(required for every role but robot)."
        ),
    ] = None,
) -> None:
    """Create a bearer token; prints it last (only its sha256 is stored).

    A robot token belongs to its robot (--role robot --robot NAME); any other token belongs
    to a person (--user NAME) and acts for them, with their role or a lower one an admin's
    role covers. Examples:

      ozmimic token create --role robot --robot kiosk-1 --name "hall kiosk"

      ozmimic token create --user ada                  # acts as ada, with ada's role
    """
    from ozmimic.auth import service
    from ozmimic.errors import ServiceError

    with migrated_session(load_settings()) as session:
        try:
            owner = service.find_user(session, username=user) if user is not None else None
            token_role = role or (owner.role if owner is not None else None)
            if token_role is None:
                console.print("[red]give --role (or --user NAME for a token acting as them)[/red]")
                raise typer.Exit(2)
            token_name = name or (owner.username if owner is not None else None)
            if token_name is None:
                console.print("[red]give --name: what the token is for[/red]")
                raise typer.Exit(2)
            record, token = service.create_token(
                session, token_name, token_role, robot, actor="cli", owner=owner
            )
        except ServiceError as error:
            console.print(f"[red]{error.message}[/red]")
            raise typer.Exit(1) from error
        owned_by = service.owner_of(record, owner.username if owner is not None else None)
        console.print(f"token {record.id} ({record.role}, belongs to {owned_by})")
    typer.echo(token)


@app.command("list")
def token_list() -> None:
    """List tokens with their owner (user:NAME or robot:NAME), who made them, last use."""
    from ozmimic.auth import service

    table = Table("id", "name", "role", "owner", "made by", "prefix", "last used", "revoked")
    with migrated_session(load_settings()) as session:
        for t, username in service.list_tokens(session):
            table.add_row(
                str(t.id),
                t.name,
                t.role,
                service.owner_of(t, username),
                t.created_by or "",
                t.prefix + "…",
                str(t.last_used_at or ""),
                str(t.revoked_at or ""),
            )
    print_table(table)


@app.command("revoke")
def token_revoke(token_id: Annotated[int, typer.Argument(help="Token id (see list).")]) -> None:
    """Revoke a token at once (running servers refuse it from their next request)."""
    from ozmimic.auth import service
    from ozmimic.errors import ServiceError

    with migrated_session(load_settings()) as session:
        try:
            service.revoke_token(session, token_id, actor="cli")
        except ServiceError as error:
            console.print(f"[red]{error.message}[/red]")
            raise typer.Exit(1) from error
    console.print(f"token {token_id} revoked")
