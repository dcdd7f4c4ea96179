"""Service-level imitation benchmark: does the running service learn a wizard? (issue 17.4)

Each wizard family and seed gets a real ``ozmimic serve`` of its own (fresh SQLite file),
driven only through the REST contract (bench/imitation/protocol.py): 60 ``wizard``
dialogs, ``POST /api/v1/models/retrain``, 20 ``autonomous`` dialogs (every act the robot
receives compared with what the wizard would have chosen from the same belief — the
watcher: from the same true state), then 200 ``dagger`` dialogs whose visitors change
halfway from the paper's simulator (``ozmimic.sim``) to the bench's restless visitor, the
server retraining every E = 20 dialogs and each version scored on the E dialogs after it.
ECE (10 bins) of the suggestion confidence the API returns, against whether the wizard
agreed, on the autonomous and on the dagger (unseen) turns.

Wizards (bench/imitation/wizards.py): ``curator`` and ``host`` decide from the belief
alone, ``inconsistent`` is ``host`` slipping on 5% of turns, ``watcher`` decides from the
visitor's true state; for it the bench also estimates offline the best any policy on φ(b)
reaches on the same observations (bench/imitation/ceiling.py). Seeds 0–2 were for tuning;
1000–1002 are the report seeds (the default). Prints a table per wizard family and, last,
the mean autonomous agreement after 60 demonstrations over the belief-deciding wizards.

    .venv/bin/python bench/service_imitation.py [--seeds 1000,1001,1002] [--wizards …]
        [--quick] [--out results.json] [--parallel 3] [--robots 4]
"""

from __future__ import annotations

import argparse
import json
import multiprocessing
import queue
import resource
import signal
import statistics
import sys
import time
from collections.abc import Callable
from concurrent.futures import Future, ProcessPoolExecutor
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
sys.path[:0] = [str(ROOT), str(ROOT / "backend")]

from bench.imitation.ceiling import CeilingConfig, offline_reference  # noqa: E402
from bench.imitation.protocol import ProtocolConfig, RunResult, run_protocol  # noqa: E402
from bench.imitation.wizards import WIZARDS  # noqa: E402
from rich.console import Console  # noqa: E402
from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn  # noqa: E402
from rich.table import Table  # noqa: E402

REPORT_SEEDS = (1000, 1001, 1002)
TUNING_SEEDS = (0, 1, 2)
# A smoke test in about two minutes: each run starts a server (~14 s of CPU, a minute on
# this shared machine), so one run (a belief wizard that slips; the watcher runs offline).
QUICK_WIZARDS = ("inconsistent",)
GOAL = 0.95


def _f(value: float | None, digits: int = 3) -> str:
    return "–" if value is None else f"{value:.{digits}f}"


def _mean(values: list[float | None]) -> float | None:
    kept = [v for v in values if v is not None]
    return statistics.fmean(kept) if kept else None


# ---- offline references (a process of their own, beside the served runs) ---------------
def offline_jobs(wizards: list[str], seeds: list[int], quick: bool) -> list[tuple[Any, ...]]:
    """Every wizard after 60 demonstrations with the visitors of the autonomous phase; the
    watcher's ceiling (many dialogs) with those and the restless visitors of the second
    dagger half."""
    config = CeilingConfig.quick() if quick else CeilingConfig()
    jobs = []
    for wizard in wizards:
        populations = ("sim", "restless") if wizard == "watcher" else ("sim",)
        for population in populations:
            for seed in seeds:
                jobs.append((wizard, population, seed, config, wizard == "watcher"))
    return jobs


def _raise_interrupt(*_: object) -> None:
    raise KeyboardInterrupt


def _offline(job: tuple[Any, ...]) -> dict[str, Any]:
    return offline_reference(*job)


def _served(
    wizard: str, seed: int, config: ProtocolConfig, updates: Any, start_lock: Any
) -> RunResult:
    """One run in a process of its own (robots' HTTP clients do not share one GIL)."""
    signal.signal(signal.SIGTERM, _raise_interrupt)  # unwind: the run stops its server

    def progress(phase: str, done: int) -> None:
        updates.put((wizard, seed, phase, done))

    updates.put((wizard, seed, "starting its server", 0))
    return run_protocol(wizard, seed, config, progress, start_lock=start_lock)


# ---- report ---------------------------------------------------------------------------
def family_table(wizard: str, runs: list[RunResult], offline: list[dict[str, Any]]) -> Table:
    rule_differs = wizard == "inconsistent"
    table = Table(title=f"{wizard}" + (" (belief)" if WIZARDS[wizard].belief_deciding else ""))
    table.add_column("seed")
    table.add_column("after 60: agreement", justify="right")
    if rule_differs:
        table.add_column("vs its rules", justify="right")
    table.add_column("turns", justify="right")
    table.add_column("ECE", justify="right")
    table.add_column("offline, 60 demos", justify="right")
    table.add_column("dagger: sim", justify="right")
    table.add_column("dagger: restless", justify="right")
    table.add_column("dagger ECE", justify="right")
    table.add_column("dagger versions", justify="right")
    for run in runs:
        ref = next((o for o in offline if o["seed"] == run.seed and o["population"] == "sim"), None)
        auto, dagger = run.autonomous, run.dagger
        cells = [str(run.seed), _f(auto["agreement"])]
        if rule_differs:
            cells.append(_f(auto["agreement_rule"]))
        versions = str(len(run.dagger_versions))
        cells += [
            str(auto["turns"]),
            _f(auto["calibration_ece"]),
            _f(ref["demonstrations"]["agreement"]) if ref else "–",
            _f(dagger.get("sim_agreement")),
            _f(dagger.get("restless_agreement")),
            _f(dagger["calibration_ece"]),
            versions,
        ]
        table.add_row(*cells)
    if len(runs) > 1:
        mean_cells = ["mean", _f(_mean([r.autonomous["agreement"] for r in runs]))]
        if rule_differs:
            mean_cells.append(_f(_mean([r.autonomous["agreement_rule"] for r in runs])))
        mean_cells += [
            str(sum(r.autonomous["turns"] for r in runs)),
            _f(_mean([r.autonomous["calibration_ece"] for r in runs])),
            _f(
                _mean(
                    [o["demonstrations"]["agreement"] for o in offline if o["population"] == "sim"]
                )
            ),
            _f(_mean([r.dagger.get("sim_agreement") for r in runs])),
            _f(_mean([r.dagger.get("restless_agreement") for r in runs])),
            _f(_mean([r.dagger["calibration_ece"] for r in runs])),
            "",
        ]
        table.add_row(*mean_cells)
    return table


def version_table(wizard: str, runs: list[RunResult]) -> Table:
    """Dagger versions in the order they served: the k-th version of each seed side by side."""
    table = Table(title=f"{wizard}: dagger, each version on the E dialogs after it")
    table.add_column("k", justify="right")
    table.add_column("visitors")
    for run in runs:
        table.add_column(f"seed {run.seed}: v (trained on) β agreement / turns", justify="right")
    depth = max((len(r.dagger_versions) for r in runs), default=0)
    for k in range(depth):
        populations: set[str] = set()
        cells = []
        for run in runs:
            if k >= len(run.dagger_versions):
                cells.append("")
                continue
            v = run.dagger_versions[k]
            populations.update(v["populations"])
            beta = "/".join(f"{b:g}" for b in v["betas"])
            cells.append(
                f"v{v['version']} ({v['trained_on_dialogs']}) β={beta} "
                f"{_f(v['agreement'])} / {v['turns']}"
            )
        table.add_row(str(k + 1), "+".join(sorted(populations)), *cells)
    return table


@dataclass
class Outcome:
    """Everything a bench run produced."""

    config: ProtocolConfig
    wizards: list[str]
    seeds: list[int]
    parallel: int
    results: list[RunResult] = field(default_factory=list)
    offline: list[dict[str, Any]] = field(default_factory=list)
    errors: list[str] = field(default_factory=list)
    wall_seconds: float = 0.0
    cpu_seconds: float = 0.0
    child_cpu_seconds: float = 0.0


def run_all(
    console: Console,
    wizards: list[str],
    seeds: list[int],
    config: ProtocolConfig,
    parallel: int,
    quick: bool,
    on_result: Callable[[Outcome], None] | None = None,
) -> Outcome:
    """Every (wizard, seed) run, ``parallel`` at once, and the offline references beside;
    ``on_result(outcome so far)`` after each finished run (e.g. to save what is done)."""
    outcome = Outcome(config, wizards, seeds, parallel)
    started = time.perf_counter()
    per_run = config.wizard_dialogs + config.autonomous_dialogs + config.dagger_dialogs
    spawn = multiprocessing.get_context("spawn")
    columns = (
        TextColumn("{task.description}"),
        BarColumn(),
        MofNCompleteColumn(),
        TextColumn("{task.fields[phase]}"),
    )
    with (
        Progress(*columns, console=console) as progress,
        spawn.Manager() as manager,
        ProcessPoolExecutor(max_workers=1, mp_context=spawn) as offline_pool,
        ProcessPoolExecutor(max_workers=max(1, parallel), mp_context=spawn) as pool,
    ):
        updates = manager.Queue()
        start_lock = manager.Lock()
        jobs = offline_jobs(wizards, seeds, quick)
        offline_task = progress.add_task("offline references", total=len(jobs), phase="")
        offline_futures = [offline_pool.submit(_offline, job) for job in jobs]
        tasks = {}
        futures: dict[Future[RunResult], tuple[str, int]] = {}
        for wizard in wizards:
            for seed in seeds:
                tasks[wizard, seed] = progress.add_task(
                    f"{wizard} / {seed}", total=per_run, phase="waiting"
                )
                job = pool.submit(_served, wizard, seed, config, updates, start_lock)
                futures[job] = (wizard, seed)
        pending: set[Future[Any]] = set(futures) | set(offline_futures)
        try:
            _collect(pending, futures, updates, tasks, offline_task, progress, outcome, on_result)
        except KeyboardInterrupt:
            # Stop the runs too (each stops its server as it unwinds), then give up.
            for executor in (pool, offline_pool):
                processes = list((getattr(executor, "_processes", None) or {}).values())
                executor.shutdown(wait=False, cancel_futures=True)
                for process in processes:
                    process.terminate()
            raise
    outcome.wall_seconds = time.perf_counter() - started
    own = resource.getrusage(resource.RUSAGE_SELF)
    children = resource.getrusage(resource.RUSAGE_CHILDREN)
    outcome.cpu_seconds = own.ru_utime + own.ru_stime
    outcome.child_cpu_seconds = children.ru_utime + children.ru_stime
    return outcome


def _collect(
    pending: set[Future[Any]],
    futures: dict[Future[RunResult], tuple[str, int]],
    updates: Any,
    tasks: dict[tuple[str, int], Any],
    offline_task: Any,
    progress: Progress,
    outcome: Outcome,
    on_result: Callable[[Outcome], None] | None,
) -> None:
    """Follow the runs' progress and gather their results as they finish."""
    while pending:
        try:
            wizard, seed, phase, done = updates.get(timeout=0.5)
            progress.update(tasks[wizard, seed], completed=done, phase=phase)
        except queue.Empty:
            pass
        finished = {f for f in pending if f.done()}
        pending -= finished
        for future in finished:
            run = futures.get(future)
            try:
                result = future.result()
            except Exception as error:  # one failed run must not hide the others
                what = f"{run[0]} / {run[1]}" if run else "offline reference"
                outcome.errors.append(f"{what}: {type(error).__name__}: {error}")
                progress.console.print(f"[red]{outcome.errors[-1]}[/red]")
                continue
            if run is None:
                outcome.offline.append(result)
                progress.advance(offline_task)
                continue
            outcome.results.append(result)
            progress.update(tasks[run], phase="done")
            progress.console.print(run_line(result))
            if on_result is not None:
                on_result(outcome)


def run_line(run: RunResult) -> str:
    """One line per finished run (printed as it finishes, so a stopped bench says something)."""
    auto, dagger = run.autonomous, run.dagger
    return (
        f"{run.wizard} / {run.seed} done in {run.timings['total_seconds']:.0f} s: autonomous "
        f"agreement after {auto['demonstrations']} demonstrations {_f(auto['agreement'])} "
        f"({auto['turns']} turns, ECE {_f(auto['calibration_ece'])}); dagger "
        f"{_f(dagger['agreement'])} over {len(run.dagger_versions)} versions "
        f"(ECE {_f(dagger['calibration_ece'])})"
    )


def print_report(console: Console, outcome: Outcome) -> str:
    """The tables, the watcher's ceiling, timings; returns the headline (printed last)."""
    config = outcome.config
    for error in outcome.errors:
        console.print(f"[red]{error}[/red]")
    for wizard in outcome.wizards:
        runs = sorted((r for r in outcome.results if r.wizard == wizard), key=lambda r: r.seed)
        if not runs:
            continue
        references = [o for o in outcome.offline if o["wizard"] == wizard]
        console.print(family_table(wizard, runs, references))
        console.print(version_table(wizard, runs))
        if wizard == "watcher":
            for line in watcher_lines(runs, references, config):
                console.print(line)
    checks = [r.checks for r in outcome.results]
    console.print(
        f"checks: {sum(c['dialogs'] for c in checks)} dialogs, "
        f"{sum(c['turns'] for c in checks)} turns; decisions made from a belief the dialog "
        f"does not store: {sum(c['belief_mismatches'] for c in checks)}; waits for a "
        f"scheduled retrain that timed out: {sum(c['retrain_waits_timed_out'] for c in checks)}"
    )
    per_run = ", ".join(
        f"{r.wizard}/{r.seed} {r.timings['total_seconds']:.0f} s "
        f"(server start {r.timings['server_start_seconds']:.0f} s)"
        for r in sorted(outcome.results, key=lambda r: (r.wizard, r.seed))
    )
    console.print(
        f"timings: wall {outcome.wall_seconds:.0f} s for {len(outcome.results)} runs "
        f"({outcome.parallel} at once); CPU {outcome.cpu_seconds:.0f} s in the bench process, "
        f"{outcome.child_cpu_seconds:.0f} s in its children (runs, servers, offline); "
        f"per run: {per_run}"
    )
    belief = [r.autonomous["agreement"] for r in outcome.results if r.belief_deciding]
    names = sorted({r.wizard for r in outcome.results if r.belief_deciding})
    return (
        f"autonomous agreement after {config.wizard_dialogs} demonstrations, mean over the "
        f"belief-deciding wizards ({', '.join(names)}) × seeds "
        f"{', '.join(map(str, outcome.seeds))}: {_f(_mean(belief))} (goal ≥ {GOAL})"
    )


def watcher_lines(
    runs: list[RunResult], references: list[dict[str, Any]], config: ProtocolConfig
) -> list[str]:
    """The watcher's served figures beside the offline ceiling on the same visitors."""
    lines = []
    for population in ("sim", "restless"):
        refs = [o for o in references if o["population"] == population]
        if not refs:
            continue
        if population == config.visitors_before:
            where = f"autonomous agreement after {config.wizard_dialogs} demonstrations"
            served = _mean([r.autonomous["agreement"] for r in runs])
        else:
            where = "dagger agreement with these visitors"
            served = _mean([r.dagger.get(f"{population}_agreement") for r in runs])
        many = refs[0]["many"]["train_dialogs"]
        ceiling = _mean([o["many"]["agreement"] for o in refs])
        lines.append(
            f"watcher, {population} visitors: {where} {_f(served)}; the best any policy "
            f"reaches on the same observations (offline, {many} watcher-labelled dialogs, "
            f"hand-crafted θ): {_f(ceiling)}"
        )
    return lines


def write_json(path: Path, outcome: Outcome) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    data = {
        "config": {
            "wizards": outcome.wizards,
            "seeds": outcome.seeds,
            "parallel": outcome.parallel,
            "protocol": asdict(outcome.config),
        },
        "runs": [r.to_json() for r in outcome.results],
        "offline": outcome.offline,
        "errors": outcome.errors,
        "wall_seconds": outcome.wall_seconds,
        "cpu_seconds": outcome.cpu_seconds,
        "child_cpu_seconds": outcome.child_cpu_seconds,
    }
    path.write_text(json.dumps(data, indent=1, default=str))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        "--seeds",
        default=None,
        help="comma-separated; default the report seeds 1000,1001,1002 "
        "(with --quick: tuning seed 0)",
    )
    parser.add_argument(
        "--wizards",
        default=None,
        help=f"comma-separated; default all: {','.join(WIZARDS)} "
        f"(with --quick: {','.join(QUICK_WIZARDS)})",
    )
    parser.add_argument("--quick", action="store_true", help="tiny sizes, for a smoke test")
    parser.add_argument("--out", type=Path, default=None, help="write every result as JSON")
    parser.add_argument("--parallel", type=int, default=3, help="runs (servers) at once")
    parser.add_argument("--robots", type=int, default=4, help="robots per run at once")
    parser.add_argument(
        "--retrain-executor",
        choices=("thread", "process"),
        default="thread",
        help="the servers' OZMIMIC_RETRAIN_EXECUTOR (see ProtocolConfig)",
    )
    parser.add_argument(
        "--wizard-reads",
        choices=("answer", "dialog"),
        default="answer",
        help="where the wizard reads the belief (see ProtocolConfig)",
    )
    parser.add_argument(
        "--dagger-dialogs",
        type=int,
        default=None,
        help="dagger dialogs after the autonomous ones (default 200; 0: the headline only)",
    )
    args = parser.parse_args()
    chosen = args.wizards or ",".join(QUICK_WIZARDS if args.quick else WIZARDS)
    wizards = [w.strip() for w in chosen.split(",") if w.strip()]
    for name in wizards:
        if name not in WIZARDS:
            parser.error(f"unknown wizard {name!r}; choose from {', '.join(WIZARDS)}")
    default_seeds = TUNING_SEEDS[:1] if args.quick else REPORT_SEEDS
    seeds = [int(s) for s in args.seeds.split(",")] if args.seeds else list(default_seeds)
    overrides = {
        "robots": args.robots,
        "retrain_executor": args.retrain_executor,
        "wizard_reads": args.wizard_reads,
    }
    if args.dagger_dialogs is not None:
        overrides["dagger_dialogs"] = args.dagger_dialogs
    config = ProtocolConfig.quick(**overrides) if args.quick else ProtocolConfig(**overrides)
    console = Console()
    if not console.is_terminal:  # a log file: room for the tables
        console = Console(width=170)
    console.print(
        f"service imitation bench: wizards {', '.join(wizards)}; seeds {seeds}; "
        f"{config.wizard_dialogs} wizard + {config.autonomous_dialogs} autonomous + "
        f"{config.dagger_dialogs} dagger dialogs per run (visitors {config.visitors_before} → "
        f"{config.visitors_after} halfway through dagger), E = {config.retrain_every}, "
        f"{config.robots} robots per run, {args.parallel} runs at once, retrains in a "
        f"{config.retrain_executor}, the wizard reads the belief from the {config.wizard_reads}"
    )
    # SIGTERM (a stopped session) unwinds like Ctrl-C, so every server is stopped.
    signal.signal(signal.SIGTERM, _raise_interrupt)
    out = args.out
    save = (lambda so_far: write_json(out, so_far)) if out is not None else None
    outcome = run_all(console, wizards, seeds, config, args.parallel, args.quick, save)
    headline = print_report(console, outcome)
    if out is not None:
        write_json(out, outcome)
        console.print(f"wrote {out}")
    print(headline)


if __name__ == "__main__":
    main()
