"""`ozmimic serve` and `ozmimic openapi`: the HTTP service and its schema."""

from __future__ import annotations

import json
import sys
from typing import Annotated

import typer

from ozmimic.cli.common import console, load_settings, migrated_session
from ozmimic.ops.network import is_loopback
from ozmimic.settings import Settings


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
    from ozmimic.app.server import Server
    from ozmimic.ops.logging import configure_logging

    settings = load_settings()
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
    with migrated_session(settings) as session:
        generated = ensure_admin(session, settings)
    shown = "localhost" if is_loopback(host) else host
    if generated:
        console.print(
            f"[bold green]Log in at http://{shown}:{port} as admin / {generated}[/bold green]"
            "  (shown once; set OZMIMIC_ADMIN_PASSWORD to choose it)"
        )
    else:
        console.print(f"Serving on http://{shown}:{port}")
    app = create_app(settings)
    # Our middleware writes the access log (JSON, with the request id); uvicorn's is off.
    config = uvicorn.Config(
        app, host=host, port=port, log_level="warning", access_log=False, log_config=None
    )
    server = Server(config, app)
    server.run()
    if not server.started:  # the port taken, the lifespan failed: uvicorn said why
        raise typer.Exit(3)


def openapi() -> None:
    """Print the OpenAPI schema as /openapi.json serves it (with the acts of
    OZMIMIC_DOMAIN as enums) without starting a server."""
    from ozmimic.app import create_app
    from ozmimic.domain import load_domain
    from ozmimic.ops.openapi import served_openapi

    settings = Settings(env="development")
    schema = served_openapi(create_app(settings), load_domain(settings.domain))
    typer.echo(json.dumps(schema, indent=2))
