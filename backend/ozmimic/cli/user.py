"""`ozmimic user …`: people who log in from the browser."""

from __future__ import annotations

import sys
from typing import Annotated

import typer
from rich.table import Table

from ozmimic.cli.common import console, load_settings, migrated_session, print_table

app = typer.Typer(
    help="People who log in from the browser (and own the non-robot tokens).", no_args_is_help=True
)


@app.command("list")
def user_list() -> None:
    """List people: role, whether they may log in, how many live tokens they own."""
    from ozmimic.auth import service

    table = Table("id", "username", "role", "active", "live tokens", "created")
    with migrated_session(load_settings()) as session:
        for user, live_tokens in service.list_users_with_tokens(session):
            table.add_row(
                str(user.id),
                user.username,
                user.role,
                "yes" if user.is_active else "disabled",
                str(live_tokens),
                str(user.created_at),
            )
    print_table(table)


@app.command("disable")
def user_disable(name: Annotated[str, typer.Argument(help="Username.")]) -> None:
    """Disable a user: no more logins, and their sessions and tokens are revoked at once
    (audited as user.disabled and user.credentials_revoked, actor "cli")."""
    from ozmimic.auth import service
    from ozmimic.errors import ServiceError

    with migrated_session(load_settings()) as session:
        try:
            user = service.find_user(session, username=name)
            if not user.is_active:
                console.print(f"user {name} is already disabled")
                return
            revoked = service.disable_user(session, user, actor="cli")
        except ServiceError as error:
            console.print(f"[red]{error.message}[/red]")
            raise typer.Exit(1) from error
    console.print(
        f"user {name} disabled; revoked {len(revoked.token_ids)} token(s) and "
        f"{revoked.sessions} session(s)"
    )


@app.command("delete")
def user_delete(
    name: Annotated[str, typer.Argument(help="Username.")],
    yes: Annotated[bool, typer.Option("--yes", help="Do not ask.")] = False,
) -> None:
    """Delete a user with their sessions and tokens (audited as user.deleted with what was
    removed, actor "cli"). Labels and audit entries keep their name."""
    from ozmimic.auth import service
    from ozmimic.errors import ServiceError

    if not yes and not typer.confirm(f"delete user {name} and every token they own?"):
        raise typer.Exit(1)
    with migrated_session(load_settings()) as session:
        try:
            user = service.find_user(session, username=name)
            removed = service.delete_user(session, user, actor="cli")
        except ServiceError as error:
            console.print(f"[red]{error.message}[/red]")
            raise typer.Exit(1) from error
    console.print(
        f"user {name} deleted with {len(removed.token_ids)} token(s) and "
        f"{removed.sessions} live session(s)"
    )


@app.command("create")
def user_create(
    name: Annotated[str, typer.Argument(help="Username.")],
    role: Annotated[str, typer.Option(help="wizard | researcher | admin")],
) -> None:
    """Create a user; the password is read from stdin (prompted on a terminal)."""
    from ozmimic.auth import service
    from ozmimic.errors import ServiceError

    if sys.stdin.isatty():
        password = typer.prompt("password", hide_input=True, confirmation_prompt=True)
    else:
        password = sys.stdin.readline().rstrip("\n")
    with migrated_session(load_settings()) as session:
        try:
            service.create_user(session, name, password, role, actor="cli")
        except ServiceError as error:
            console.print(f"[red]{error.message}[/red]")
            raise typer.Exit(1) from error
    console.print(f"user {name} ({role}) created")


@app.command("set-role")
def user_set_role(
    name: Annotated[str, typer.Argument(help="Username.")],
    role: Annotated[str, typer.Option(help="wizard | researcher | admin")],
) -> None:
    """Change a user's role (audited as user.role_changed, actor "cli"). Any change but a
    promotion to admin revokes their sessions and tokens at once."""
    from ozmimic.auth import service
    from ozmimic.errors import ServiceError

    with migrated_session(load_settings()) as session:
        try:
            user = service.find_user(session, username=name)
            old = user.role
            service.update_user(session, user, actor="cli", role=role)
        except ServiceError as error:
            console.print(f"[red]{error.message}[/red]")
            raise typer.Exit(1) from error
    console.print(f"user {name}: {old} -> {role}")
