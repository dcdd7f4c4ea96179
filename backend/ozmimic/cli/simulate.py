"""`ozmimic robot-sim`: simulated robots against a server (the fleet is `cli.robot_sim`)."""

from __future__ import annotations

from typing import Annotated

import typer

from ozmimic.cli.common import console


def robot_sim(
    url: Annotated[str, typer.Option(help="Server base URL.")] = "http://127.0.0.1:8000",
    token: Annotated[str, typer.Option(help="Admin token (creates robot tokens).")] = "",
    robots: Annotated[int, typer.Option(help="Simulated robots.")] = 4,
    dialogs: Annotated[int, typer.Option(help="Dialogs per robot.")] = 5,
    mode: Annotated[str, typer.Option(help="wizard | dagger | supervised | autonomous")] = "wizard",
    beta: Annotated[float | None, typer.Option(help="dagger β.")] = None,
    teacher: Annotated[
        str, typer.Option(help="Scripted wizard: polite|strict|guessing")
    ] = "polite",
    seed: Annotated[int, typer.Option(help="Random seed.")] = 0,
    silence: Annotated[
        float,
        typer.Option(
            min=0.0,
            max=1.0,
            help="supervised: share of proposals the wizard lets run out to their deadline.",
        ),
    ] = 0.5,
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
            silence=silence,
        )
    )
    for error in report.errors:
        console.print(f"[red]{error}[/red]")
    console.print(
        f"{report.dialogs} dialogs, {report.turns} turns in {report.seconds:.1f} s "
        f"({report.turns / max(report.seconds, 1e-9):.1f} turns/s); "
        f"observation p50 {report.p50_ms:.1f} ms, p99 {report.p99_ms:.1f} ms"
    )
    if mode in ("autonomous", "dagger", "supervised"):
        console.print(report.agreement_line(teacher))
