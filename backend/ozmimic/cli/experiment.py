"""`ozmimic experiment …`: reproduce the paper's evaluation (section 5) from one command.

Mounted into the main CLI by `ozmimic.cli` (``app.add_typer(experiment_app,
name="experiment")``).
"""

from __future__ import annotations

import time
from dataclasses import replace
from pathlib import Path
from typing import TYPE_CHECKING

import typer
from rich.console import Console
from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn

if TYPE_CHECKING:
    from ozmimic.sim.experiment import ExperimentConfig, ExperimentResult
    from ozmimic.sim.protocols import Protocol

app = typer.Typer(help="Reproduce the paper's experiments (simulated users, teachers).")


@app.callback()
def experiment() -> None:
    """Reproduce the paper's experiments (simulated users, scripted teachers)."""


def _ints(text: str) -> tuple[int, ...]:
    return tuple(int(part) for part in text.split(",") if part.strip())


def _names(text: str) -> tuple[str, ...]:
    return tuple(part.strip() for part in text.split(",") if part.strip())


def _seeds(text: str) -> tuple[int, ...]:
    """``1000-1019`` or ``0,3,7`` (or both, comma-separated)."""
    out: list[int] = []
    for part in _names(text):
        if "-" in part[1:]:
            first, last = part.split("-", 1)
            out += range(int(first), int(last) + 1)
        else:
            out.append(int(part))
    return tuple(dict.fromkeys(out))


def _protocols(protocol: str, ablations: str) -> list[Protocol]:
    from ozmimic.sim.protocols import PROTOCOLS, protocol_named

    try:
        rows = [protocol_named(protocol)]
        names = tuple(PROTOCOLS) if ablations.strip() == "all" else _names(ablations)
        rows += [protocol_named(n) for n in names if n != rows[0].name]
    except ValueError as exc:
        raise typer.BadParameter(str(exc)) from exc
    return rows


def _config(
    dialogs: int,
    changes: str,
    users: str,
    teachers: str,
    every: int,
    horizon: int,
    beta: float,
    table_dialogs: str,
    seed: int,
    jobs: int,
    quick: bool,
) -> ExperimentConfig:
    from ozmimic.sim.experiment import ExperimentConfig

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
    )
    if quick:
        config = replace(
            config, demo_dialogs_per_user=2, demo_sampled_per_round=10, demo_rounds=1, table_folds=3
        )
    return config


def _run_with_progress(configs: list[ExperimentConfig], jobs: int) -> list[ExperimentResult]:
    from ozmimic.sim.experiment import n_jobs_total, run_experiments

    columns = (
        TextColumn("[bold]{task.description}"),
        BarColumn(),
        TextColumn("{task.completed}/{task.total} runs"),
        TimeElapsedColumn(),
    )
    with Progress(*columns, console=Console()) as progress:
        total = sum(n_jobs_total(c) for c in configs)
        task = progress.add_task("experiment", total=total)

        def advance(description: str) -> None:
            progress.update(task, advance=1, description=description)

        return run_experiments(configs, progress=advance, n_jobs=jobs)


DIALOGS = typer.Option(500, help="Dialogs in the lifetime.")
CHANGES = typer.Option("200,400", help="User type switches after these dialogs.")
USERS = typer.Option("interested,chatter,passive", help="User types, in order.")
EVERY = typer.Option(20, "--every", help="E: dialogs per iteration (retraining).")
HORIZON = typer.Option(80, help="H: dialogs kept in the dataset.")
BETA = typer.Option(1.0, help="β₁, the first iterations' teacher probability.")
TABLE_DIALOGS = typer.Option("1,100,300,500", help="Dialogs tabled in Table 3.")
JOBS = typer.Option(2, help="Worker processes (teacher × variant runs).")
QUICK = typer.Option(False, help="Tiny demonstrations (a smoke test of the pipeline).")
PROTOCOL = typer.Option(
    "paper",
    help="The run's protocol: paper (Algorithm 1 as written), service, an addition "
    "(teacher_dataset, sampled_dialogs, anchored_prior, boundary_queries, "
    "nonlinear_learner, relabel, derived_features) or additions joined by '+'.",
)


@app.command()
def paper(
    out: Path = typer.Option(Path("experiment"), "--out", help="Directory for the outputs."),
    dialogs: int = DIALOGS,
    changes: str = CHANGES,
    users: str = USERS,
    teachers: str = typer.Option("polite,strict,guessing", help="Teachers to run."),
    every: int = EVERY,
    horizon: int = HORIZON,
    beta: float = BETA,
    table_dialogs: str = TABLE_DIALOGS,
    seed: int = typer.Option(0, help="Random seed (everything is reproducible from it)."),
    jobs: int = JOBS,
    protocol: str = PROTOCOL,
    ablations: str = typer.Option(
        "",
        "--ablations",
        "--ablation",
        help="More rows: 'all' (each addition alone, then layered, and the service's "
        "configuration) or protocol names, comma-separated.",
    ),
    ablation_teachers: str = typer.Option(
        "polite", help="Teachers the ablation rows run for (Table 3 and Fig. 5 are polite's)."
    ),
    quick: bool = QUICK,
) -> None:
    """Run section 5: demonstrations, then Algorithm 1 static and dynamic, per teacher.

    Writes table3.csv, fig5.csv, ablations.csv (with a protocol column), report.md (its
    first section: how the run differs from the paper), fig4.png, fig5.png and
    results.json to OUT.
    """
    from ozmimic.sim.report import write_report

    config = _config(
        dialogs, changes, users, teachers, every, horizon, beta, table_dialogs, seed, jobs, quick
    )
    config = replace(
        config,
        protocols=tuple(_protocols(protocol, ablations)),
        ablation_teachers=_names(ablation_teachers),
    )
    started = time.perf_counter()
    result = _run_with_progress([config], jobs)[0]
    paths = write_report(result, out)
    console = Console()
    console.print(
        f"[green]done[/green] in {time.perf_counter() - started:.0f} s wall "
        f"({result.cpu_seconds:.0f} s of job CPU, {len(config.protocols)} protocol(s)); wrote:"
    )
    for path in paths.values():
        console.print(f"  {path}")


@app.command()
def passes(
    out: Path = typer.Option(Path("passes"), "--out", help="Directory for the outputs."),
    seeds: str = typer.Option(
        "1000-1019", help="Seeds: the report seeds 1000-1019 by default (choices: 0-19)."
    ),
    protocol: str = PROTOCOL,
    dialogs: int = DIALOGS,
    changes: str = CHANGES,
    users: str = USERS,
    every: int = EVERY,
    horizon: int = HORIZON,
    beta: float = BETA,
    table_dialogs: str = TABLE_DIALOGS,
    jobs: int = JOBS,
    quick: bool = QUICK,
) -> None:
    """Table 3's pass counts over seeds: polite, dynamic, the check at dialogs 100/300/500,
    with 95% Wilson intervals. Writes passes.csv, passes.json and passes.md to OUT."""
    from ozmimic.sim.passes import write_passes

    config = _config(
        dialogs, changes, users, "polite", every, horizon, beta, table_dialogs, 0, jobs, quick
    )
    config = replace(config, variants=("dynamic",), protocols=tuple(_protocols(protocol, "")))
    chosen = _seeds(seeds)
    started = time.perf_counter()
    results = _run_with_progress([replace(config, seed=s) for s in chosen], jobs)
    wall = time.perf_counter() - started
    summary, paths = write_passes(results, out, wall)
    console = Console()
    for line in summary:
        console.print(line)
    console.print(f"[green]done[/green] in {wall:.0f} s wall; wrote:")
    for path in paths.values():
        console.print(f"  {path}")
