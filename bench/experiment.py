"""Wall time of the paper's full experiment (3 teachers × static/dynamic × 500 dialogs).

Baseline in the same run: the sum of the per-run CPU-bound job times, i.e. what one
process would take; the ratio is the parallel speed-up on this machine's cores. The
last line is the headline: the experiment's wall time (goal: < 180 s on 2 cores).

This VM's speed drifts (the same run took 150 s and 176 s within an hour), so the script
also times a fixed reference loop before and after: compare wall times across machines
or sessions only together with it.

    .venv/bin/python bench/experiment.py [--out DIR] [--jobs N]
"""

from __future__ import annotations

import argparse
import tempfile
import time
import timeit
from pathlib import Path

from ozmimic.sim.experiment import ExperimentConfig, run_experiment
from ozmimic.sim.report import passive_finding, table3_check, write_report


def reference_ms() -> float:
    """Best of 5 of `sum(range(10**6))` in ms (as `python -m timeit` reports it)."""
    return min(timeit.repeat("sum(range(10**6))", number=10, repeat=5)) / 10 * 1e3


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--out", type=Path, default=None)
    parser.add_argument("--jobs", type=int, default=2)
    args = parser.parse_args()
    reference_before = reference_ms()
    started = time.perf_counter()
    result = run_experiment(
        ExperimentConfig(n_jobs=args.jobs),
        progress=lambda s: print(f"{time.perf_counter() - started:7.1f} s  {s}", flush=True),
    )
    wall = time.perf_counter() - started
    reference_after = reference_ms()
    out = args.out or Path(tempfile.mkdtemp(prefix="ozmimic-experiment-"))
    write_report(result, out)
    serial = sum(p["seconds"] for p in result.preparations.values()) + sum(
        r["seconds"] for r in result.runs
    )
    cpu = sum(p["cpu_seconds"] for p in result.preparations.values()) + sum(
        r["cpu_seconds"] for r in result.runs
    )
    for run in result.runs:
        print(
            f"{run['teacher']:>9} {run['variant']:<8} {run['seconds']:6.1f} s "
            f"(cpu {run['cpu_seconds']:5.1f} s)"
        )
    print(
        f"total job CPU time {cpu:.1f} s (the wall time's floor on 2 idle cores: {cpu / 2:.1f} s)"
    )
    finding = passive_finding(result)
    if finding:
        a = finding["mean_after_horizon"]
        print(
            f"passive subset after the switch: static {a['static']:.2f}, dynamic {a['dynamic']:.2f}"
        )
    for c in table3_check(result):
        if c["met"] is None:
            continue
        print(
            f"Table 3 check, polite dynamic @{c['dialog']}: mean P/R "
            f"{c['mean_precision']:.3f}/{c['mean_recall']:.3f} (paper "
            f"{c['paper_mean_precision']:.3f}/{c['paper_mean_recall']:.3f}), "
            f"{len(c['below_floor'])} act(s) below 0.9: {'met' if c['met'] else 'NOT met'}"
        )
    print(f"outputs in {out}")
    print(f"sum of job times {serial:.1f} s; parallel speed-up {serial / wall:.2f}x")
    print(
        f"this machine's speed: reference loop {reference_before:.1f} ms before, "
        f"{reference_after:.1f} ms after (16-17 ms when fast, ~32 ms when slow)"
    )
    print(f"experiment wall time (3 teachers x static/dynamic x 500 dialogs): {wall:.1f} s")


if __name__ == "__main__":
    main()
