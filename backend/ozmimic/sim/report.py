"""The experiment's outputs: table3.csv, fig5.csv, ablations.csv, report.md, fig4.png,
fig5.png, results.json. Every CSV row names its protocol (`sim.protocols`)."""

from __future__ import annotations

import csv
import json
import math
from dataclasses import asdict
from pathlib import Path
from typing import Any

import numpy as np

from ozmimic.sim.disclosure import deviations, deviations_markdown
from ozmimic.sim.experiment import FIG4_PARAMETERS, ExperimentResult
from ozmimic.sim.protocols import human_could_label

# Table 3 of the paper ("polite" teacher, lifelong model learning): (precision, recall)
# at dialogs 1 (teacher dataset), 100, 300, 500; None where the act did not occur.
PAPER_TABLE3: dict[str, tuple[tuple[float, float] | None, ...]] = {
    "present": ((0.95, 0.99), (0.99, 0.99), (0.99, 0.99), (1.0, 0.99)),
    "resume_present": ((0.9, 0.82), (1.0, 0.94), (0.88, 0.92), (0.97, 1.0)),
    "offer_more": ((0.77, 0.77), (0.96, 0.93), (0.97, 0.92), (0.98, 0.99)),
    "offer_questions": ((0.62, 0.87), (1.0, 0.99), (0.97, 0.94), (1.0, 0.91)),
    "respond_on-topic": ((1.0, 1.0), (0.98, 1.0), (1.0, 1.0), None),
    "respond_off-topic": ((1.0, 1.0), (0.89, 1.0), (0.98, 1.0), None),
    "ask_repeat": ((1.0, 0.75), (1.0, 1.0), (1.0, 1.0), (1.0, 1.0)),
    "end": ((0.78, 0.86), (0.95, 0.97), (0.96, 0.98), (0.96, 1.0)),
}
PAPER_DIALOGS = (1, 100, 300, 500)
SUBSETS = ("interested", "chatter", "passive")


def paper_means() -> dict[int, tuple[float, float]]:
    """Mean precision and recall over the acts of each column of the paper's Table 3."""
    out = {}
    for col, dialog in enumerate(PAPER_DIALOGS):
        cells = [v[col] for v in PAPER_TABLE3.values() if v[col] is not None]
        out[dialog] = (
            float(np.mean([c[0] for c in cells])),  # type: ignore[index]
            float(np.mean([c[1] for c in cells])),  # type: ignore[index]
        )
    return out


# The check on Table 3: at these dialogs every act that occurs has precision and
# recall >= CHECK_FLOOR, and the mean over acts is at least the paper's column mean.
CHECK_DIALOGS = (100, 300, 500)
CHECK_FLOOR = 0.9


def table3_check(
    result: ExperimentResult,
    teacher: str = "polite",
    variant: str = "dynamic",
    protocol: str | None = None,
) -> list[dict[str, Any]]:
    """Whether Table 3 meets the check at each of `CHECK_DIALOGS`, and by how much.

    One entry per checkpoint: ``met`` (None when the run has no table there), the means
    over the acts that occur beside the paper's, and every act below the floor.
    `protocol` None: the run's own.
    """
    name = protocol or result.config.protocol.name
    run = result.run(teacher, variant, name)
    reference = paper_means()
    out: list[dict[str, Any]] = []
    for dialog in CHECK_DIALOGS:
        table = None if run is None else run["tables"].get(str(dialog))
        entry: dict[str, Any] = {
            "protocol": name,
            "teacher": teacher,
            "variant": variant,
            "dialog": dialog,
            "paper_mean_precision": reference[dialog][0],
            "paper_mean_recall": reference[dialog][1],
        }
        if not table:
            out.append({**entry, "met": None})
            continue
        cells = table["per_act"]
        precision = float(np.mean([c["precision"] for c in cells.values()]))
        recall = float(np.mean([c["recall"] for c in cells.values()]))
        below = [
            {"act": act, **c}
            for act, c in cells.items()
            if min(c["precision"], c["recall"]) < CHECK_FLOOR
        ]
        met = not below and precision >= reference[dialog][0] and recall >= reference[dialog][1]
        out.append(
            {
                **entry,
                "met": met,
                "mean_precision": precision,
                "mean_recall": recall,
                "below_floor": below,
            }
        )
    return out


TABLE3_COLUMNS = [
    "protocol",
    "teacher",
    "variant",
    "dialog",
    "act",
    "precision",
    "recall",
    "support",
]
FIG5_COLUMNS = ["protocol", "teacher", "variant", "dialog", "subset", "accuracy"]


def table3_rows(result: ExperimentResult) -> list[dict[str, Any]]:
    """Rows protocol, teacher, variant, dialog, act, precision, recall, support."""
    rows = []
    for run in result.runs:
        for dialog, table in run["tables"].items():
            if table is None:
                continue
            for act, cell in table["per_act"].items():
                rows.append(
                    {
                        "protocol": run["protocol"],
                        "teacher": run["teacher"],
                        "variant": run["variant"],
                        "dialog": int(dialog),
                        "act": act,
                        "precision": round(cell["precision"], 4),
                        "recall": round(cell["recall"], 4),
                        "support": cell["support"],
                    }
                )
    return rows


def fig5_rows(result: ExperimentResult) -> list[dict[str, Any]]:
    """Rows protocol, teacher, variant, dialog, subset, accuracy."""
    rows = []
    for run in result.runs:
        for point in run["timeline"]:
            for subset, acc in point["ground_truth_accuracy"].items():
                rows.append(
                    {
                        "protocol": run["protocol"],
                        "teacher": run["teacher"],
                        "variant": run["variant"],
                        "dialog": point["dialog"],
                        "subset": subset,
                        "accuracy": round(acc, 4),
                    }
                )
    return rows


def _write_csv(path: Path, rows: list[dict[str, Any]], columns: list[str]) -> None:
    with path.open("w", newline="") as fh:
        writer = csv.DictWriter(fh, fieldnames=columns)
        writer.writeheader()
        writer.writerows(rows)


def passive_finding(
    result: ExperimentResult, teacher: str = "polite", protocol: str | None = None
) -> dict[str, Any] | None:
    """Fig. 5's finding: passive-subset accuracy, dynamic vs static, after the last switch."""
    name = protocol or result.config.protocol.name
    runs = {
        r["variant"]: r for r in result.runs if r["teacher"] == teacher and r["protocol"] == name
    }
    if not {"static", "dynamic"} <= set(runs) or "passive" not in result.config.user_types:
        return None
    schedule = result.config.schedule()
    start = schedule.starts[list(schedule.types).index("passive")]
    # Evaluations once the dataset holds only passive dialogs, and all after the switch.
    full = start - 1 + result.config.horizon

    def values(variant: str, first: int, key: str = "ground_truth_accuracy") -> list[float]:
        return [
            p[key]["passive"]
            for p in runs[variant]["timeline"]
            if p["dialog"] >= first and p["dialog"] > start - 1 and key in p
        ]

    after = {v: values(v, start) for v in ("static", "dynamic")}
    settled = {v: values(v, full) for v in ("static", "dynamic")}
    ceiling = {v: values(v, full, "teacher_agreement") for v in ("static", "dynamic")}
    return {
        "protocol": name,
        "teacher": teacher,
        "passive_from_dialog": start,
        "mean_after_switch": {v: float(np.mean(x)) if x else None for v, x in after.items()},
        "mean_after_horizon": {v: float(np.mean(x)) if x else None for v, x in settled.items()},
        "final": {v: runs[v]["timeline"][-1]["ground_truth_accuracy"]["passive"] for v in runs},
        "teacher_after_horizon": {v: float(np.mean(x)) if x else None for v, x in ceiling.items()},
    }


def plot_fig4(result: ExperimentResult, path: Path) -> None:
    """Learned model parameters over the lifetime, one panel per parameter (dynamic runs)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    labels = [label for label, _, _ in FIG4_PARAMETERS]
    ncols = 3
    nrows = -(-len(labels) // ncols)
    fig, grid = plt.subplots(nrows, ncols, figsize=(4.6 * ncols, 3.4 * nrows), squeeze=False)
    axes_flat = list(grid.flat)
    for ax in axes_flat[len(labels) :]:
        ax.axis("off")
    changes = result.config.changes
    own = [r for r in result.runs if r["protocol"] == result.config.protocol.name]
    for ax, label in zip(axes_flat, labels, strict=False):
        for run in own:
            if run["variant"] != "dynamic":
                continue
            xs = [p["dialog"] for p in run["timeline"]]
            ys = [p["parameters"][label] for p in run["timeline"]]
            ax.plot(xs, ys, marker=".", label=run["teacher"])
        for c in changes:
            ax.axvline(c, color="grey", linestyle=":", linewidth=1)
        ax.set_title(label, fontsize=8)
        ax.set_xlabel("dialog")
        ax.set_ylim(-0.02, 1.02)
    axes = grid
    axes[0][0].set_ylabel("probability")
    axes[0][0].legend(fontsize=8)
    types = " → ".join(result.config.user_types)
    fig.suptitle(
        f"Fig. 4: learned parameters, H={result.config.horizon} ({types}), "
        f"protocol {result.config.protocol.name}",
        fontsize=10,
    )
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def plot_fig5(result: ExperimentResult, path: Path) -> None:
    """Ground-truth subset accuracy over the lifetime: rows teachers, static | dynamic."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    own = [r for r in result.runs if r["protocol"] == result.config.protocol.name]
    teachers = list(dict.fromkeys(r["teacher"] for r in own))
    variants = list(dict.fromkeys(r["variant"] for r in own))
    fig, axes = plt.subplots(
        len(teachers),
        len(variants),
        figsize=(5.5 * len(variants), 2.8 * len(teachers)),
        squeeze=False,
        sharey=True,
    )
    for run in own:
        ax = axes[teachers.index(run["teacher"])][variants.index(run["variant"])]
        xs = [p["dialog"] for p in run["timeline"]]
        for subset in run["timeline"][0]["ground_truth_accuracy"]:
            ys = [p["ground_truth_accuracy"][subset] for p in run["timeline"]]
            ax.plot(xs, ys, marker=".", label=f"{subset} subset")
        for c in result.config.changes:
            ax.axvline(c, color="grey", linestyle=":", linewidth=1)
        ax.set_title(f"{run['teacher']}, {run['variant']}", fontsize=9)
        ax.set_ylim(0.0, 1.02)
        ax.set_xlabel("dialog")
    for row in axes:
        row[0].set_ylabel("accuracy")
    axes[0][0].legend(fontsize=8, loc="lower left")
    fig.suptitle(
        "Fig. 5: effective policies on the recorded ground-truth subsets, protocol "
        f"{result.config.protocol.name}",
        fontsize=10,
    )
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _fmt(value: float | None) -> str:
    return (
        "-" if value is None or (isinstance(value, float) and math.isnan(value)) else f"{value:.2f}"
    )


def markdown_table3(
    result: ExperimentResult, teacher: str, variant: str, protocol: str | None = None
) -> str:
    """Table 3 for one teacher/variant, with the paper's numbers beside ours for polite."""
    run = result.run(teacher, variant, protocol)
    if run is None:
        return ""
    dialogs = sorted(int(d) for d in run["tables"])
    acts = list(PAPER_TABLE3)
    for table in run["tables"].values():
        if table:
            acts += [a for a in table["per_act"] if a not in acts]
    with_paper = teacher == "polite"
    header = ["act"]
    for d in dialogs:
        header += [f"P@{d}", f"R@{d}", f"n@{d}"] + ([f"paper P/R@{d}"] if with_paper else [])
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    means: dict[int, list[tuple[float, float]]] = {d: [] for d in dialogs}
    for act in acts:
        cells = [act]
        for d in dialogs:
            table = run["tables"].get(str(d))
            cell = table["per_act"].get(act) if table else None
            if cell:
                cells += [_fmt(cell["precision"]), _fmt(cell["recall"]), str(cell["support"])]
                means[d].append((cell["precision"], cell["recall"]))
            else:
                cells += ["-", "-", "0"]
            if with_paper:
                col = PAPER_DIALOGS.index(d) if d in PAPER_DIALOGS else None
                ref = PAPER_TABLE3.get(act, (None,) * 4)[col] if col is not None else None
                cells.append(f"{ref[0]:.2f}/{ref[1]:.2f}" if ref else "-")
        lines.append("| " + " | ".join(cells) + " |")
    mean_cells = ["**mean**"]
    ref_means = paper_means()
    for d in dialogs:
        ps = [m[0] for m in means[d]]
        rs = [m[1] for m in means[d]]
        mean_cells += [
            _fmt(float(np.mean(ps)) if ps else None),
            _fmt(float(np.mean(rs)) if rs else None),
            "",
        ]
        if with_paper:
            ref = ref_means.get(d)
            mean_cells.append(f"{ref[0]:.2f}/{ref[1]:.2f}" if ref else "-")
    lines.append("| " + " | ".join(mean_cells) + " |")
    return "\n".join(lines)


def _table_means(table: dict[str, Any] | None) -> tuple[float, float] | None:
    if not table:
        return None
    cells = table["per_act"].values()
    return (
        float(np.mean([c["precision"] for c in cells])),
        float(np.mean([c["recall"] for c in cells])),
    )


def label_budget(run: dict[str, Any] | None, horizon: int) -> dict[str, float] | None:
    """Mean per retraining once D holds H dialogs: the classifier's rows with a teacher
    label (window turns, other rows, of which queries) and the teacher calls the
    retraining made (relabels, sampled dialogs' acts, queries)."""
    if run is None:
        return None
    full = [p for p in run["timeline"][1:] if p.get("dataset_dialogs", 0) >= horizon]
    if not full:
        return None

    def mean(key: str) -> float:
        return float(np.mean([p[key] for p in full]))

    window, extra, queries = mean("window_rows"), mean("extra_rows"), mean("n_teacher_queries")
    return {
        "window_rows": window,
        "other_rows": extra + queries,
        "query_rows": queries,
        "teacher_calls": mean("teacher_calls"),
        "rows_per_window_turn": (window + extra + queries) / window if window else float("nan"),
    }


def ablation_rows(
    result: ExperimentResult, teacher: str = "polite", variant: str = "dynamic"
) -> list[dict[str, Any]]:
    """One row per protocol: Table 3 means per checkpoint and the check, Fig. 5's passive
    subset (static and dynamic, once D holds only passive dialogs), the teacher labels per
    retraining, whether a human wizard could have given them, and the CPU time."""
    rows = []
    dialogs = sorted(result.config.table_dialogs)
    for protocol in result.config.protocols:
        run = result.run(teacher, variant, protocol.name)
        row: dict[str, Any] = {"protocol": protocol.name, "teacher": teacher, "variant": variant}
        for d in dialogs:
            means = _table_means(None if run is None else run["tables"].get(str(d)))
            row[f"mean_precision@{d}"] = None if means is None else round(means[0], 4)
            row[f"mean_recall@{d}"] = None if means is None else round(means[1], 4)
        for c in table3_check(result, teacher, variant, protocol.name):
            row[f"check@{c['dialog']}"] = c["met"]
        fits = {} if run is None else run.get("training_fit", {})
        for d in dialogs:
            fit = fits.get(str(d))
            row[f"training_accuracy@{d}"] = None if fit is None else round(fit["accuracy"], 4)
        finding = passive_finding(result, teacher, protocol.name)
        settled = None if finding is None else finding["mean_after_horizon"]
        ceiling = None if finding is None else finding["teacher_after_horizon"]
        for variant_name in ("static", "dynamic"):
            value = None if settled is None else settled.get(variant_name)
            row[f"passive_{variant_name}"] = None if value is None else round(value, 4)
            value = None if ceiling is None else ceiling.get(variant_name)
            row[f"passive_teacher_{variant_name}"] = None if value is None else round(value, 4)
        budget = label_budget(run, result.config.horizon) or {}
        for key in ("window_rows", "other_rows", "query_rows", "teacher_calls"):
            row[key] = None if key not in budget else round(budget[key], 1)
        row["rows_per_window_turn"] = (
            None
            if "rows_per_window_turn" not in budget
            else round(budget["rows_per_window_turn"], 2)
        )
        row["human_wizard_could_label"] = human_could_label(protocol)
        row["cpu_seconds"] = round(
            sum(
                r["cpu_seconds"]
                for r in result.runs
                if r["protocol"] == protocol.name and r["teacher"] == teacher
            ),
            1,
        )
        rows.append(row)
    return rows


def ablation_markdown(rows: list[dict[str, Any]], table_dialogs: tuple[int, ...]) -> list[str]:
    """The ablation table: one line per protocol."""
    if not rows:
        return []
    dialogs = sorted(table_dialogs)
    first = rows[0]
    header = ["protocol", *(f"mean P/R @{d}" for d in dialogs)]
    header += ["check 100/300/500", "passive subset static → dynamic"]
    header += ["rows per retraining (window + other)", "teacher calls per retraining"]
    header += ["human wizard could label", "CPU s"]
    lines = [
        f"## Ablations — {first['teacher']}, {first['variant']}",
        "",
        "Table 3 means over the acts that occur; the check at dialogs 100/300/500 (✓ met, "
        "✗ not, · not measured); Fig. 5's passive-subset accuracy once D holds only "
        "passive dialogs; per retraining once D holds H dialogs, the classifier's rows "
        "with a teacher label (the window's turns + D_T, sampled dialogs and queries) and "
        "how often the retraining itself asked the teacher; whether a human wizard could "
        "have given those labels; CPU seconds of the row's lifelong runs.",
        "",
        "| " + " | ".join(header) + " |",
        "|" + "---|" * len(header),
    ]
    for row in rows:
        cells = [f"`{row['protocol']}`"]
        for d in dialogs:
            p, r = row[f"mean_precision@{d}"], row[f"mean_recall@{d}"]
            cells.append("-" if p is None else f"{p:.3f}/{r:.3f}")
        marks = {True: "✓", False: "✗", None: "·"}
        cells.append("".join(marks[row.get(f"check@{d}")] for d in CHECK_DIALOGS))
        cells.append(f"{_fmt(row['passive_static'])} → {_fmt(row['passive_dynamic'])}")
        if row["window_rows"] is None:
            cells += ["-", "-"]
        else:
            cells.append(f"{row['window_rows']:.0f} + {row['other_rows']:.0f}")
            cells.append(f"{row['teacher_calls']:.0f}")
        cells += [row["human_wizard_could_label"], f"{row['cpu_seconds']:.0f}"]
        lines.append("| " + " | ".join(cells) + " |")
    lines.append("")
    return lines


def write_report(result: ExperimentResult, out: Path) -> dict[str, Path]:
    """Write every output file into `out`; returns their paths."""
    out.mkdir(parents=True, exist_ok=True)
    paths = {
        "table3": out / "table3.csv",
        "fig5_csv": out / "fig5.csv",
        "ablations": out / "ablations.csv",
        "fig4": out / "fig4.png",
        "fig5": out / "fig5.png",
        "results": out / "results.json",
        "report": out / "report.md",
    }
    t3 = table3_rows(result)
    _write_csv(paths["table3"], t3, TABLE3_COLUMNS)
    f5 = fig5_rows(result)
    _write_csv(paths["fig5_csv"], f5, FIG5_COLUMNS)
    ablations = ablation_rows(result)
    _write_csv(paths["ablations"], ablations, list(ablations[0]) if ablations else ["protocol"])
    plot_fig4(result, paths["fig4"])
    plot_fig5(result, paths["fig5"])
    finding = passive_finding(result)
    check = table3_check(result)
    results = {
        "settings": result.settings(),
        "seed": result.config.seed,
        "protocol": result.config.protocol.name,
        "seconds": result.seconds,
        "cpu_seconds": result.cpu_seconds,
        "deviations": [asdict(d) for d in deviations(result.config)],
        "paper_table3": {k: list(v) for k, v in PAPER_TABLE3.items()},
        "table3": t3,
        "fig5": f5,
        "fig4": [
            {
                "protocol": r["protocol"],
                "teacher": r["teacher"],
                "variant": r["variant"],
                "dialog": p["dialog"],
                **p["parameters"],
            }
            for r in result.runs
            for p in r["timeline"]
        ],
        "passive_finding": finding,
        "table3_check": check,
        "ablations": ablations,
        "runs": result.runs,
        "demonstrations": {
            name: {
                k: v
                for k, v in p.items()
                if k not in ("ground_truth", "theta0", "pi_star", "teacher_dataset")
            }
            for name, p in result.preparations.items()
        },
    }
    paths["results"].write_text(json.dumps(results, indent=1, default=_json_default))
    paths["report"].write_text(_report_markdown(result, finding, check, ablations))
    return paths


def _json_default(value: Any) -> Any:
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, tuple):
        return list(value)
    return repr(value)


def fit_markdown(result: ExperimentResult, teacher: str = "polite") -> list[str]:
    """The dynamic run's classifier scored on its own training turns, per checkpoint."""
    run = result.run(teacher, "dynamic")
    fits = {} if run is None else run.get("training_fit", {})
    if not fits:
        return []
    lines = [
        f"Training fit ({teacher}, dynamic): the classifier scored on the very window turns "
        "it was trained on — what its learner can represent of the teacher at all.",
        "",
        "| dialog | training accuracy | acts with training recall < 0.9 |",
        "|---|---|---|",
    ]
    for dialog, fit in sorted(fits.items(), key=lambda kv: int(kv[0])):
        low = ", ".join(f"{a} {r:.2f}" for a, r in sorted(fit["recall"].items()) if r < 0.9)
        lines.append(f"| {dialog} | {fit['accuracy']:.3f} | {low or 'none'} |")
    lines.append("")
    return lines


def check_markdown(check: list[dict[str, Any]]) -> list[str]:
    """The Table 3 check as Markdown lines: one row per checkpoint, met or not."""
    if not check:
        return []
    first = check[0]
    lines = [
        f"## Table 3 check — {first['teacher']}, {first['variant']}, protocol "
        f"`{first.get('protocol', '?')}`",
        "",
        f"At each dialog: every act that occurs has precision and recall ≥ {CHECK_FLOOR}, "
        "and the mean over the acts is at least the paper's mean for that column.",
        "",
        "| dialog | mean P/R (ours) | mean P/R (paper) | acts below "
        f"{CHECK_FLOOR} (P/R, n) | met |",
        "|---|---|---|---|---|",
    ]
    for c in check:
        paper = f"{c['paper_mean_precision']:.3f}/{c['paper_mean_recall']:.3f}"
        if c["met"] is None:
            lines.append(f"| {c['dialog']} | - | {paper} | - | not measured |")
            continue
        below = ", ".join(
            f"{b['act']} ({b['precision']:.2f}/{b['recall']:.2f}, {b['support']})"
            for b in c["below_floor"]
        )
        lines.append(
            f"| {c['dialog']} | {c['mean_precision']:.3f}/{c['mean_recall']:.3f} | {paper} | "
            f"{below or 'none'} | {'**yes**' if c['met'] else '**no**'} |"
        )
    lines.append("")
    return lines


def _report_markdown(
    result: ExperimentResult,
    finding: dict[str, Any] | None,
    check: list[dict[str, Any]] | None = None,
    ablations: list[dict[str, Any]] | None = None,
) -> str:
    c = result.config
    own = c.protocol.name
    parts = [
        "# Experiment: lifelong imitation learning (paper, section 5)",
        "",
        *deviations_markdown(c),
        "## Settings",
        "",
        f"Protocol `{own}`; {c.n_dialogs} dialogs, E={c.dialogs_per_iteration}, "
        f"H={c.horizon}, β₁={c.beta_initial} ({c.beta_schedule}), users "
        f"{' → '.join(c.user_types)} (switches after dialogs {', '.join(map(str, c.changes))}), "
        f"seed {c.seed}, recogniser {c.recognizer_mode}; wall time {result.seconds:.0f} s, "
        f"job CPU {result.cpu_seconds:.0f} s.",
        "",
        "Precision and recall per dialog act of the effective policy, by "
        f"{c.table_folds}-fold cross-validation over the dataset at that point (dialog 1: "
        "the teacher dataset of the demonstrations; later: the last H dialogs), the folds "
        "stratified by act and grouped by dialog, so no prediction comes from a model "
        "trained on any turn of that dialog. `n` is the support; `-` marks an act that "
        "does not occur in that dataset.",
        "",
    ]
    parts += check_markdown(check or [])
    parts += fit_markdown(result)
    if ablations and len(ablations) > 1:
        parts += ablation_markdown(ablations, c.table_dialogs)
    for teacher in c.teachers:
        for variant in ("dynamic", "static"):
            if variant not in c.variants:
                continue
            parts += [
                f"## Table 3 — {teacher}, {variant} (`{own}`)",
                "",
                markdown_table3(result, teacher, variant),
                "",
            ]
    parts += [f"## Fig. 5 — the passive subset after the switch to passive users (`{own}`)", ""]
    if finding:
        start = finding["passive_from_dialog"]
        parts += [
            f"Teacher {finding['teacher']}; passive users from dialog {start}.",
            "",
            "| passive-subset accuracy | static | dynamic | dynamic − static |",
            "|---|---|---|---|",
        ]
        rows = (
            ("mean, all evaluations after the switch", finding["mean_after_switch"]),
            ("mean, once D holds only passive dialogs", finding["mean_after_horizon"]),
            ("at the last dialog", finding["final"]),
            (
                "the teacher itself on those beliefs, once D holds only passive dialogs",
                finding.get("teacher_after_horizon", {}),
            ),
        )
        for title, pair in rows:
            s_, d_ = pair.get("static"), pair.get("dynamic")
            diff = None if s_ is None or d_ is None else d_ - s_
            parts.append(f"| {title} | {_fmt(s_)} | {_fmt(d_)} | {_fmt(diff)} |")
        parts.append("")
    else:
        parts += ["(needs both variants and a passive phase)", ""]
    parts += [
        "Ground truth: each subset is the teacher's demonstration dialogs recorded with one "
        "user type, with the labels the teacher gave while recording them; an effective "
        "policy (θ_i, π̂_i) filters them with θ_i and is scored against those labels. No "
        "lifelong training set holds one of them. The last row scores the teacher's own "
        "decisions on the beliefs each θ gives those dialogs against the recorded labels: "
        "what a perfect imitator under that θ would score. The labels were given on "
        "beliefs under the hand-crafted θ, which the static variant keeps.",
        "",
        "![Fig. 4](fig4.png)",
        "",
        "![Fig. 5](fig5.png)",
        "",
    ]
    return "\n".join(parts)
