"""`ozmimic model …`: model versions (θ + policy)."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer
from rich.console import Console
from rich.table import Table

from ozmimic.cli.common import console, migrated_runtime

app = typer.Typer(help="Model versions (θ + policy).", no_args_is_help=True)


@app.command("list")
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
    with migrated_runtime() as runtime, runtime.read_sessionmaker() as session:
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


@app.command("activate")
def model_activate(version_id: Annotated[int, typer.Argument(help="Version id.")]) -> None:
    """Make a version active (every server picks it up on its next turn)."""
    from ozmimic.errors import ServiceError
    from ozmimic.registry import service

    with migrated_runtime() as runtime:
        try:
            with runtime.sessionmaker.begin() as session:
                service.activate(session, runtime, version_id, "cli")
        except ServiceError as error:
            console.print(f"[red]{error.message}[/red]")
            raise typer.Exit(1) from error
    console.print(f"version {version_id} is active")


@app.command("export")
def model_export(
    version_id: Annotated[int, typer.Argument(help="Version id.")],
    output: Annotated[Path | None, typer.Option(help="File (default: stdout).")] = None,
) -> None:
    """Write a version's θ and policy as JSON."""
    from ozmimic.errors import ServiceError
    from ozmimic.registry import service

    with migrated_runtime() as runtime:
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


@app.command("retrain")
def model_retrain(
    horizon: Annotated[int | None, typer.Option(help="Use the last H ended dialogs.")] = None,
    activate: Annotated[
        bool, typer.Option(help="Activate the new version if it passes the held-out gate.")
    ] = True,
) -> None:
    """EM + policy on the last H ended dialogs; stores a new version and activates it unless
    it regresses on the held-out teacher dialogs."""
    from ozmimic.retraining import RetrainJob, RetrainRunner

    with migrated_runtime() as runtime:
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
