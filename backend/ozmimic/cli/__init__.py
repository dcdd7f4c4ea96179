"""The `ozmimic` command line."""

from __future__ import annotations

import json
import sys
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import TYPE_CHECKING, Annotated

import typer
from rich.console import Console
from rich.table import Table
from sqlalchemy.orm import Session

from ozmimic.cli.experiment import app as experiment_app
from ozmimic.ops.network import is_loopback
from ozmimic.settings import Settings

if TYPE_CHECKING:
    from ozmimic.app.runtime import Runtime

app = typer.Typer(help="ozmimic: a Wizard-of-Oz console that learns.", no_args_is_help=True)
db_app = typer.Typer(help="Database schema and backups.", no_args_is_help=True)
token_app = typer.Typer(
    help="Bearer tokens: a robot's, or a person's (acting for them, dying with them).",
    no_args_is_help=True,
)
user_app = typer.Typer(
    help="People who log in from the browser (and own the non-robot tokens).",
    no_args_is_help=True,
)
model_app = typer.Typer(help="Model versions (θ + policy).", no_args_is_help=True)
app.add_typer(db_app, name="db")
app.add_typer(token_app, name="token")
app.add_typer(user_app, name="user")
app.add_typer(model_app, name="model")
app.add_typer(experiment_app, name="experiment")
console = Console(stderr=True)


def _print_table(table: Table) -> None:
    # Piped (a script, grep) rich would wrap cells at 80 columns; one row per line instead.
    out = Console() if sys.stdout.isatty() else Console(width=240)
    out.print(table)


def _settings() -> Settings:
    try:
        return Settings()
    except ValueError as error:
        console.print(f"[red]configuration error:[/red] {error}")
        raise typer.Exit(2) from error


@contextmanager
def _session(settings: Settings) -> Iterator[Session]:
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


@app.command()
def serve(
    host: Annotated[str, typer.Option(help="Interface to bind.")] = "127.0.0.1",
    port: Annotated[int, typer.Option(help="TCP port.")] = 8000,
    scheduler: Annotated[
        bool,
        typer.Option(
            "--scheduler/--no-scheduler",
            help="Run the retrain scheduler in this process (off when a worker retrains).",
        ),
    ] = True,
) -> None:
    """Apply migrations, seed the admin and model 1, and serve the API and the console."""
    import uvicorn

    from ozmimic.app import create_app
    from ozmimic.app.seed import ensure_admin
    from ozmimic.ops.logging import configure_logging

    settings = _settings()
    if not scheduler:
        settings = settings.model_copy(update={"scheduler": False})
    configure_logging(settings.log_level, settings.log_format)
    sys.setswitchinterval(settings.gil_switch_interval_ms / 1000)
    if not is_loopback(host) and not settings.admin_password:
        console.print(
            f"[red]refusing to bind to {host}:[/red] set OZMIMIC_ADMIN_PASSWORD before serving "
            "beyond loopback"
        )
        raise typer.Exit(2)
    with _session(settings) as session:
        generated = ensure_admin(session, settings)
    shown = "localhost" if is_loopback(host) else host
    if generated:
        console.print(
            f"[bold green]Log in at http://{shown}:{port} as admin / {generated}[/bold green]"
            "  (shown once; set OZMIMIC_ADMIN_PASSWORD to choose it)"
        )
    else:
        console.print(f"Serving on http://{shown}:{port}")
    # Our middleware writes the access log (JSON, with the request id); uvicorn's is off.
    uvicorn.run(
        create_app(settings),
        host=host,
        port=port,
        log_level="warning",
        access_log=False,
        log_config=None,
    )


@db_app.command("upgrade")
def db_upgrade() -> None:
    """Apply every migration (alembic upgrade head) to OZMIMIC_DATABASE_URL."""
    from ozmimic.db.migrate import upgrade

    settings = _settings()
    upgrade(settings.database_url)
    console.print(f"database at head: {settings.database_url}")


@db_app.command("backup")
def db_backup(
    path: Annotated[Path, typer.Argument(help="File to write (replaced atomically).")],
) -> None:
    """Copy the database to PATH while it serves (SQLite online backup, or pg_dump -Fc)."""
    from ozmimic.ops.backup import BackupError, backup

    settings = _settings()
    try:
        result = backup(settings.database_url, path)
    except BackupError as error:
        console.print(f"[red]backup failed:[/red] {error}")
        raise typer.Exit(1) from error
    console.print(f"{result.kind} backup written to {result.path} ({result.bytes} bytes)")


@db_app.command("restore")
def db_restore(
    path: Annotated[Path, typer.Argument(help="A file written by `ozmimic db backup`.")],
    yes: Annotated[bool, typer.Option("--yes", help="Do not ask; replace the data.")] = False,
) -> None:
    """Replace the database's contents with a backup. Stop every server first."""
    from ozmimic.ops.backup import BackupError, restore

    settings = _settings()
    if not yes and not typer.confirm(f"replace every row of {settings.database_url}?"):
        raise typer.Exit(1)
    try:
        result = restore(settings.database_url, path)
    except BackupError as error:
        console.print(f"[red]restore failed:[/red] {error}")
        raise typer.Exit(1) from error
    console.print(f"restored {result.kind} backup {result.path}")


@token_app.command("create")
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

    with _session(_settings()) as session:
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


@token_app.command("list")
def token_list() -> None:
    """List tokens with their owner (user:NAME or robot:NAME), who made them, last use."""
    from ozmimic.auth import service

    table = Table("id", "name", "role", "owner", "made by", "prefix", "last used", "revoked")
    with _session(_settings()) as session:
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
    _print_table(table)


@token_app.command("revoke")
def token_revoke(token_id: Annotated[int, typer.Argument(help="Token id (see list).")]) -> None:
    """Revoke a token at once (running servers refuse it from their next request)."""
    from ozmimic.auth import service
    from ozmimic.errors import ServiceError

    with _session(_settings()) as session:
        try:
            service.revoke_token(session, token_id, actor="cli")
        except ServiceError as error:
            console.print(f"[red]{error.message}[/red]")
            raise typer.Exit(1) from error
    console.print(f"token {token_id} revoked")


@user_app.command("list")
def user_list() -> None:
    """List people: role, whether they may log in, how many live tokens they own."""
    from ozmimic.auth import service

    table = Table("id", "username", "role", "active", "live tokens", "created")
    with _session(_settings()) as session:
        for user, live_tokens in service.list_users_with_tokens(session):
            table.add_row(
                str(user.id),
                user.username,
                user.role,
                "yes" if user.is_active else "disabled",
                str(live_tokens),
                str(user.created_at),
            )
    _print_table(table)


@user_app.command("disable")
def user_disable(name: Annotated[str, typer.Argument(help="Username.")]) -> None:
    """Disable a user: no more logins, and their sessions and tokens are revoked at once
    (audited as user.disabled and user.credentials_revoked, actor "cli")."""
    from ozmimic.auth import service
    from ozmimic.errors import ServiceError

    with _session(_settings()) as session:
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


@user_app.command("delete")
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
    with _session(_settings()) as session:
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


@user_app.command("create")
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
    with _session(_settings()) as session:
        try:
            service.create_user(session, name, password, role, actor="cli")
        except ServiceError as error:
            console.print(f"[red]{error.message}[/red]")
            raise typer.Exit(1) from error
    console.print(f"user {name} ({role}) created")


@user_app.command("set-role")
def user_set_role(
    name: Annotated[str, typer.Argument(help="Username.")],
    role: Annotated[str, typer.Option(help="wizard | researcher | admin")],
) -> None:
    """Change a user's role (audited as user.role_changed, actor "cli"). Any change but a
    promotion to admin revokes their sessions and tokens at once."""
    from ozmimic.auth import service
    from ozmimic.errors import ServiceError

    with _session(_settings()) as session:
        try:
            user = service.find_user(session, username=name)
            old = user.role
            service.update_user(session, user, actor="cli", role=role)
        except ServiceError as error:
            console.print(f"[red]{error.message}[/red]")
            raise typer.Exit(1) from error
    console.print(f"user {name}: {old} -> {role}")


@contextmanager
def _runtime() -> Iterator[Runtime]:
    from ozmimic.app import build_runtime
    from ozmimic.db.migrate import upgrade
    from ozmimic.registry.service import ensure_handcrafted_model

    settings = _settings()
    upgrade(settings.database_url)
    runtime = build_runtime(settings)
    with runtime.sessionmaker.begin() as session:
        ensure_handcrafted_model(session, runtime.domain)
    try:
        yield runtime
    finally:
        runtime.engine.dispose()


@model_app.command("list")
def model_list() -> None:
    """List model versions with their headline metrics."""
    from ozmimic.registry import service

    table = Table(
        "id",
        "active",
        "source",
        "trigger",
        "parent",
        "policy",
        "dialogs",
        "accuracy",
        "held-out",
        "gate",
        "created",
    )
    with _runtime() as runtime, runtime.read_sessionmaker() as session:
        for v in service.list_versions(session):
            accuracy = v.metrics.get("accuracy")
            held_out = v.metrics.get("held_out_accuracy")
            table.add_row(
                str(v.id),
                "*" if v.active else "",
                v.source,
                v.trigger or "",
                str(v.parent_id or ""),
                "yes" if v.has_policy else "",
                str(v.n_dialogs),
                f"{accuracy:.3f}" if isinstance(accuracy, float) else "",
                f"{held_out:.3f}" if isinstance(held_out, float) else "",
                str((v.gate or {}).get("decision", "")),
                str(v.created_at),
            )
    Console().print(table)


@model_app.command("activate")
def model_activate(version_id: Annotated[int, typer.Argument(help="Version id.")]) -> None:
    """Make a version active (every server picks it up on its next turn)."""
    from ozmimic.errors import ServiceError
    from ozmimic.registry import service

    with _runtime() as runtime:
        try:
            with runtime.sessionmaker.begin() as session:
                service.activate(session, runtime, version_id, "cli")
        except ServiceError as error:
            console.print(f"[red]{error.message}[/red]")
            raise typer.Exit(1) from error
    console.print(f"version {version_id} is active")


@model_app.command("export")
def model_export(
    version_id: Annotated[int, typer.Argument(help="Version id.")],
    output: Annotated[Path | None, typer.Option(help="File (default: stdout).")] = None,
) -> None:
    """Write a version's θ and policy as JSON."""
    from ozmimic.errors import ServiceError
    from ozmimic.registry import service

    with _runtime() as runtime:
        try:
            with runtime.read_sessionmaker() as session:
                exported = service.export_version(session, version_id)
        except ServiceError as error:
            console.print(f"[red]{error.message}[/red]")
            raise typer.Exit(1) from error
    text = exported.model_dump_json(indent=2)
    if output is None:
        typer.echo(text)
    else:
        output.write_text(text)
        console.print(f"wrote {output}")


@model_app.command("retrain")
def model_retrain(
    horizon: Annotated[int | None, typer.Option(help="Use the last H ended dialogs.")] = None,
    activate: Annotated[
        bool, typer.Option(help="Activate the new version if it passes the held-out gate.")
    ] = True,
) -> None:
    """EM + policy on the last H ended dialogs; stores a new version and activates it unless
    it regresses on the held-out teacher dialogs."""
    from ozmimic.retraining import RetrainJob, RetrainRunner

    with _runtime() as runtime:
        runner = RetrainRunner(runtime.settings, runtime.engine, runtime.domain)
        outcome = runner.run(
            RetrainJob(trigger="cli", actor="cli", horizon=horizon, activate=activate)
        )
    if outcome.version_id is None:
        console.print(f"[red]no version stored ({outcome.status}):[/red] {outcome.reason}")
        raise typer.Exit(1)
    accuracy = outcome.metrics.get("held_out_accuracy")
    console.print(
        f"version {outcome.version_id} {outcome.status} from {outcome.n_dialogs} dialogs in "
        f"{outcome.seconds:.1f} s (held-out accuracy {accuracy}): {outcome.reason}"
    )


@app.command()
def worker() -> None:
    """Run the retrain scheduler only (no HTTP): after every E dialogs and/or N minutes."""
    import signal
    import threading

    from ozmimic.app.background import run_worker
    from ozmimic.ops.logging import configure_logging

    settings = _settings()
    configure_logging(settings.log_level, settings.log_format)
    stop = threading.Event()
    for signum in (signal.SIGTERM, signal.SIGINT):
        signal.signal(signum, lambda *_: stop.set())
    with _runtime() as runtime:
        console.print(
            f"worker: retrain every {settings.retrain_every_dialogs or '-'} dialogs / "
            f"{settings.retrain_interval_minutes or '-'} min, H = {settings.retrain_horizon}"
        )
        run_worker(runtime, stop)


@app.command()
def openapi() -> None:
    """Print the OpenAPI schema as /openapi.json serves it (with the acts of
    OZMIMIC_DOMAIN as enums) without starting a server."""
    from ozmimic.app import create_app
    from ozmimic.domain import load_domain
    from ozmimic.ops.openapi import served_openapi

    settings = Settings(env="development")
    schema = served_openapi(create_app(settings), load_domain(settings.domain))
    typer.echo(json.dumps(schema, indent=2))


@app.command("robot-sim")
def robot_sim(
    url: Annotated[str, typer.Option(help="Server base URL.")] = "http://127.0.0.1:8000",
    token: Annotated[str, typer.Option(help="Admin token (creates robot tokens).")] = "",
    robots: Annotated[int, typer.Option(help="Simulated robots.")] = 4,
    dialogs: Annotated[int, typer.Option(help="Dialogs per robot.")] = 5,
    mode: Annotated[str, typer.Option(help="wizard | dagger | autonomous")] = "wizard",
    beta: Annotated[float | None, typer.Option(help="dagger β.")] = None,
    teacher: Annotated[
        str, typer.Option(help="Scripted wizard: polite|strict|guessing")
    ] = "polite",
    seed: Annotated[int, typer.Option(help="Random seed.")] = 0,
) -> None:
    """Run N simulated robots with simulated visitors and a scripted wizard against a server."""
    from ozmimic.cli.robot_sim import SimulationConfig, run_simulation

    if not token:
        console.print("[red]--token (an admin token) is required[/red]")
        raise typer.Exit(2)
    report = run_simulation(
        SimulationConfig(
            url=url,
            admin_token=token,
            robots=robots,
            dialogs_per_robot=dialogs,
            mode=mode,
            beta=beta,
            teacher=teacher,
            seed=seed,
        )
    )
    for error in report.errors:
        console.print(f"[red]{error}[/red]")
    console.print(
        f"{report.dialogs} dialogs, {report.turns} turns in {report.seconds:.1f} s "
        f"({report.turns / max(report.seconds, 1e-9):.1f} turns/s); "
        f"observation p50 {report.p50_ms:.1f} ms, p99 {report.p99_ms:.1f} ms"
    )
    if mode in ("autonomous", "dagger"):
        console.print(report.agreement_line(teacher))


@app.command()
def version() -> None:
    """Print the version."""
    from ozmimic import __version__

    typer.echo(__version__)
