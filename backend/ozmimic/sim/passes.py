"""Table 3's check over many seeds: how often it passes, with a 95% Wilson interval.

Choices are made on `TUNING_SEEDS` (0–19) only; the pass counts to report come from
`REPORT_SEEDS` (1000–1019), on which nothing was chosen. Each seed is one polite,
dynamic lifetime with its own demonstrations; a seed changes the users, the recogniser's
noise, the demonstrations and the folds.
"""

from __future__ import annotations

import csv
import json
import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from ozmimic.sim.experiment import REPORT_SEEDS, TUNING_SEEDS, ExperimentResult
from ozmimic.sim.report import CHECK_DIALOGS, table3_check


def wilson_interval(passed: int, total: int, z: float = 1.959964) -> tuple[float, float]:
    """The Wilson score interval for a binomial proportion (95% for the default z)."""
    if total <= 0:
        return (0.0, 1.0)
    if not 0 <= passed <= total:
        raise ValueError("need 0 <= passed <= total")
    p = passed / total
    denominator = 1 + z * z / total
    centre = (p + z * z / (2 * total)) / denominator
    half = z * math.sqrt(p * (1 - p) / total + z * z / (4 * total * total)) / denominator
    return (max(0.0, centre - half), min(1.0, centre + half))


def seed_set(seeds: Sequence[int]) -> str:
    """Which kind of seeds these are: ``report``, ``tuning`` or ``other``."""
    if set(seeds) <= set(REPORT_SEEDS):
        return "report"
    if set(seeds) <= set(TUNING_SEEDS):
        return "tuning"
    return "other"


def pass_rows(results: Sequence[ExperimentResult]) -> list[dict[str, Any]]:
    """One row per seed: the check at each of `CHECK_DIALOGS` and the means there."""
    rows = []
    for result in results:
        row: dict[str, Any] = {"protocol": result.config.protocol.name, "seed": result.config.seed}
        for c in table3_check(result):
            d = c["dialog"]
            row[f"met@{d}"] = c["met"]
            row[f"mean_precision@{d}"] = c.get("mean_precision")
            row[f"mean_recall@{d}"] = c.get("mean_recall")
            row[f"below_floor@{d}"] = ";".join(
                f"{b['act']} {b['precision']:.2f}/{b['recall']:.2f} (n={b['support']})"
                for b in c.get("below_floor", [])
            )
        rows.append(row)
    return rows


def pass_summary(rows: Sequence[dict[str, Any]]) -> dict[str, Any]:
    """Pass counts per checkpoint, all three together, and over every checkpoint, with
    95% Wilson intervals (the last treats a seed's checkpoints as independent, which
    they are not: read it as a summary, the per-checkpoint counts as the result)."""
    seeds = [r["seed"] for r in rows]
    out: dict[str, Any] = {
        "protocol": rows[0]["protocol"] if rows else None,
        "seeds": seeds,
        "seed_set": seed_set(seeds),
        "n": len(rows),
    }

    def entry(passed: int, total: int) -> dict[str, Any]:
        low, high = wilson_interval(passed, total)
        return {"passed": passed, "total": total, "wilson95": [low, high]}

    for d in CHECK_DIALOGS:
        measured = [r[f"met@{d}"] for r in rows if r[f"met@{d}"] is not None]
        out[f"@{d}"] = entry(sum(bool(m) for m in measured), len(measured))
    every = [all(r[f"met@{d}"] for d in CHECK_DIALOGS) for r in rows]
    out["all_three"] = entry(sum(every), len(every))
    cells = [r[f"met@{d}"] for r in rows for d in CHECK_DIALOGS if r[f"met@{d}"] is not None]
    out["checkpoints"] = entry(sum(bool(m) for m in cells), len(cells))
    return out


def summary_lines(summary: dict[str, Any]) -> list[str]:
    """The pass counts as short Markdown lines."""

    def fmt(e: dict[str, Any]) -> str:
        low, high = e["wilson95"]
        return f"{e['passed']}/{e['total']} (95% Wilson {low:.2f}–{high:.2f})"

    seeds = summary["seeds"]
    span = f"{min(seeds)}–{max(seeds)}" if seeds else "none"
    lines = [
        f"Protocol `{summary['protocol']}`, polite, dynamic; {summary['n']} seeds "
        f"({summary['seed_set']} seeds {span}).",
        "",
        "| checkpoint | passed |",
        "|---|---|",
    ]
    for d in CHECK_DIALOGS:
        lines.append(f"| dialog {d} | {fmt(summary[f'@{d}'])} |")
    lines.append(f"| all three on one seed | {fmt(summary['all_three'])} |")
    lines.append(f"| every checkpoint (not independent) | {fmt(summary['checkpoints'])} |")
    return lines


def write_passes(
    results: Sequence[ExperimentResult], out: Path, wall_seconds: float
) -> tuple[list[str], dict[str, Path]]:
    """passes.csv (one row per seed), passes.json (rows, summary, timing), passes.md."""
    out.mkdir(parents=True, exist_ok=True)
    rows = pass_rows(results)
    summary = pass_summary(rows)
    paths = {"csv": out / "passes.csv", "json": out / "passes.json", "md": out / "passes.md"}
    with paths["csv"].open("w", newline="") as fh:
        writer = csv.DictWriter(fh, fieldnames=list(rows[0]) if rows else ["seed"])
        writer.writeheader()
        writer.writerows(rows)
    cpu = sum(r.cpu_seconds for r in results)
    paths["json"].write_text(
        json.dumps(
            {"rows": rows, "summary": summary, "wall_seconds": wall_seconds, "cpu_seconds": cpu},
            indent=1,
        )
    )
    lines = summary_lines(summary)
    lines += ["", f"Wall {wall_seconds:.0f} s, job CPU {cpu:.0f} s."]
    paths["md"].write_text("\n".join(lines) + "\n")
    return lines, paths
