"""`ozmimic experiment …`: reproduce the paper's evaluation (section 5) from one command.

Mounted into the main CLI by `ozmimic.cli` (``app.add_typer(experiment_app,
name="experiment")``).
"""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import typer
from rich.console import Console
from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn

app = typer.Typer(help="Reproduce the paper's experiments (simulated users, teachers).")


@app.callback()
def experiment() -> None:
    """Reproduce the paper's experiments (simulated users, scripted teachers)."""


def _ints(text: str) -> tuple[int, ...]:
    return tuple(int(part) for part in text.split(",") if part.strip())


def _names(text: str) -> tuple[str, ...]:
    return tuple(part.strip() for part in text.split(",") if part.strip())


@app.command()
def paper(
    out: Path = typer.Option(Path("experiment"), "--out", help="Directory for the outputs."),
    dialogs: int = typer.Option(500, help="Dialogs in the lifetime."),
    changes: str = typer.Option("200,400", help="User type switches after these dialogs."),
    users: str = typer.Option("interested,chatter,passive", help="User types, in order."),
    teachers: str = typer.Option("polite,strict,guessing", help="Teachers to run."),
    every: int = typer.Option(20, "--every", help="E: dialogs per iteration (retraining)."),
    horizon: int = typer.Option(80, help="H: dialogs kept in the dataset."),
    beta: float = typer.Option(1.0, help="β₁, the first iterations' teacher probability."),
    table_dialogs: str = typer.Option("1,100,300,500", help="Dialogs tabled in Table 3."),
    seed: int = typer.Option(0, help="Random seed (everything is reproducible from it)."),
    jobs: int = typer.Option(2, help="Worker processes (teacher × variant runs)."),
    teacher_queries: bool = typer.Option(
        True,
        "--teacher-queries/--no-teacher-queries",
        help="Also train on the teacher's answers next to its decision boundaries "
        "around each window turn (docs/learning.md).",
    ),
    quick: bool = typer.Option(
        False, help="Tiny demonstrations and samples (a smoke test of the pipeline)."
    ),
) -> None:
    """Run section 5: demonstrations, then Algorithm 1 static and dynamic, per teacher.

    Writes table3.csv, report.md, fig4.png, fig5.png, fig5.csv and results.json to OUT.
    """
    from ozmimic.sim.experiment import ExperimentConfig, n_jobs_total, run_experiment
    from ozmimic.sim.report import write_report

    config = ExperimentConfig(
        teachers=_names(teachers),
        n_dialogs=dialogs,
        dialogs_per_iteration=every,
        horizon=horizon,
        beta_initial=beta,
        user_types=_names(users),
        changes=_ints(changes),
        table_dialogs=_ints(table_dialogs),
        seed=seed,
        n_jobs=jobs,
        teacher_queries=teacher_queries,
    )
    if quick:
        config = replace(
            config,
            demo_dialogs_per_user=2,
            demo_sampled_per_round=10,
            demo_rounds=1,
            oracle_dialogs=10,
            sampled_dialogs=10,
            table_folds=3,
        )
    console = Console()
    columns = (
        TextColumn("[bold]{task.description}"),
        BarColumn(),
        TextColumn("{task.completed}/{task.total} runs"),
        TimeElapsedColumn(),
    )
    with Progress(*columns, console=console) as progress:
        task = progress.add_task("experiment", total=n_jobs_total(config))

        def advance(description: str) -> None:
            progress.update(task, advance=1, description=description)

        result = run_experiment(config, progress=advance)
    paths = write_report(result, out)
    console.print(f"[green]done[/green] in {result.seconds:.0f} s; wrote:")
    for path in paths.values():
        console.print(f"  {path}")
