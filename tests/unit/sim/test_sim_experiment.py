"""The paper's experiment end to end, on a small setting; and its command.

The module's run is spied on: every Table 3 cross-validation records its folds, so the
"held-out" test checks that no turn is scored by a model that saw a turn of its dialog.
"""

from __future__ import annotations

import csv
import json
from collections.abc import Iterator
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from typer.testing import CliRunner

import ozmimic.learning.evaluation as evaluation
import ozmimic.sim.experiment as experiment
from ozmimic.cli.experiment import app
from ozmimic.sim.experiment import ExperimentConfig, ExperimentResult, run_experiment
from ozmimic.sim.report import (
    PAPER_TABLE3,
    check_markdown,
    paper_means,
    table3_check,
    write_report,
)

# Whole experiments, some in processes of their own.
pytestmark = pytest.mark.slow

SMALL = ExperimentConfig(
    teachers=("polite",),
    n_dialogs=40,
    dialogs_per_iteration=10,
    horizon=20,
    user_types=("interested", "passive"),
    changes=(20,),
    table_dialogs=(1, 20, 40),
    demo_dialogs_per_user=3,
    demo_sampled_per_round=10,
    demo_rounds=1,
    table_folds=3,
    em_max_iter=10,
    n_jobs=1,
)


@dataclass
class Folds:
    """What one Table 3 cross-validation was given and how it split the rows."""

    groups: np.ndarray  # the dialog of each scored row
    n_scored: int
    splits: list[tuple[np.ndarray, np.ndarray]] = field(default_factory=list)


@dataclass
class Spied:
    out: Path
    folds: list[Folds]
    tables: int


@pytest.fixture(scope="module")
def spied(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Spied]:
    out = tmp_path_factory.mktemp("experiment")
    folds: list[Folds] = []
    real_metrics, real_out_of_fold = experiment.cross_validated_metrics, evaluation.out_of_fold

    def metrics(policy: Any, X: Any, y: Any, **kwargs: Any) -> Any:
        folds.append(Folds(np.asarray(kwargs["groups"]), len(y)))
        return real_metrics(policy, X, y, **kwargs)

    def out_of_fold(estimator: str, X: Any, y: Any, k: int, splits: Any, seed: int) -> Any:
        folds[-1].splits = [(np.asarray(tr), np.asarray(te)) for tr, te in splits]
        return real_out_of_fold(estimator, X, y, k, splits, seed)

    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(experiment, "cross_validated_metrics", metrics)
        mp.setattr(evaluation, "out_of_fold", out_of_fold)
        result = run_experiment(SMALL)
    write_report(result, out)
    tables = sum(1 for r in result.runs for t in r["tables"].values() if t)
    yield Spied(out, folds, tables)


@pytest.fixture(scope="module")
def outputs(spied: Spied) -> Path:
    return spied.out


def read_csv(path: Path) -> list[dict[str, str]]:
    with path.open() as fh:
        return list(csv.DictReader(fh))


def test_writes_every_output(outputs: Path) -> None:
    for name in ("table3.csv", "report.md", "fig4.png", "fig5.png", "fig5.csv", "results.json"):
        assert (outputs / name).stat().st_size > 0, name
    assert (outputs / "fig4.png").read_bytes()[:4] == b"\x89PNG"


def test_table3_has_the_columns(outputs: Path) -> None:
    rows = read_csv(outputs / "table3.csv")
    assert list(rows[0]) == [
        "protocol",
        "teacher",
        "variant",
        "dialog",
        "act",
        "precision",
        "recall",
        "support",
    ]
    assert {r["protocol"] for r in rows} == {"paper"}
    assert {r["variant"] for r in rows} == {"static", "dynamic"}
    assert {int(r["dialog"]) for r in rows} == {1, 20, 40}
    for r in rows:
        assert 0.0 <= float(r["precision"]) <= 1.0 and 0.0 <= float(r["recall"]) <= 1.0
        assert int(r["support"]) > 0


def test_table3_numbers_are_held_out_by_dialog(spied: Spied) -> None:
    # Every table (dialog 1 of each teacher, and every checkpoint of every run) went
    # through the spied cross-validation; the demonstrations' table is computed once and
    # shared by both variants.
    assert len(spied.folds) == spied.tables - 1
    for folds in spied.folds:
        assert len(folds.splits) >= 2
        scored = np.zeros(folds.n_scored, dtype=int)
        for train, test in folds.splits:
            assert test.max() < folds.n_scored  # only window turns are ever scored
            trained_on = set(folds.groups[train[train < folds.n_scored]].tolist())
            assert trained_on.isdisjoint(folds.groups[test].tolist())
            scored[test] += 1
        assert (scored == 1).all()  # every turn scored exactly once


def test_fig5_csv_covers_the_subsets_over_the_lifetime(outputs: Path) -> None:
    rows = read_csv(outputs / "fig5.csv")
    assert list(rows[0]) == ["protocol", "teacher", "variant", "dialog", "subset", "accuracy"]
    assert {r["protocol"] for r in rows} == {"paper"}
    assert {r["subset"] for r in rows} == {"interested", "passive"}
    assert sorted({int(r["dialog"]) for r in rows}) == [0, 10, 20, 30, 40]


def test_results_json_has_settings_seed_and_everything_plotted(outputs: Path) -> None:
    results = json.loads((outputs / "results.json").read_text())
    assert results["seed"] == 0
    assert results["settings"]["n_dialogs"] == 40
    assert len(results["fig5"]) == len(read_csv(outputs / "fig5.csv"))
    assert len(results["table3"]) == len(read_csv(outputs / "table3.csv"))
    assert {"teacher", "variant", "dialog"} <= set(results["fig4"][0])
    static = [p for p in results["fig4"] if p["variant"] == "static"]
    dynamic = [p for p in results["fig4"] if p["variant"] == "dynamic"]
    key = "P(g_more'=true | present, g_more=true)"
    assert len({p[key] for p in static}) == 1  # θ fixed
    assert len({p[key] for p in dynamic}) > 1  # θ learned
    # the paper's protocol by default: no retraining asks the teacher anything
    assert results["protocol"] == "paper"
    assert [p["name"] for p in results["settings"]["protocols"]] == ["paper"]
    for run in results["runs"]:
        assert all(entry["teacher_calls"] == 0 for entry in run["timeline"][1:])
        assert all(entry["n_teacher_queries"] == 0 for entry in run["timeline"][1:])


def test_report_puts_the_paper_beside_ours(outputs: Path) -> None:
    report = (outputs / "report.md").read_text()
    assert "## Table 3 — polite, dynamic (`paper`)" in report
    assert "paper P/R@1" in report and "passive-subset accuracy" in report
    means = paper_means()
    assert f"{means[1][0]:.2f}/{means[1][1]:.2f}" in report
    assert set(PAPER_TABLE3) >= {"present", "end", "ask_repeat"}


def test_two_processes_give_the_same_results_and_start_runs_after_their_teacher() -> None:
    tiny = replace(
        SMALL,
        teachers=("polite", "guessing"),
        n_dialogs=10,
        horizon=10,
        changes=(),
        user_types=("passive",),
        table_dialogs=(1, 10),
    )
    seen: list[str] = []
    parallel = run_experiment(replace(tiny, n_jobs=2), progress=seen.append)
    serial = run_experiment(tiny)
    assert [(r["protocol"], r["teacher"], r["variant"]) for r in parallel.runs] == [
        ("paper", "polite", "static"),
        ("paper", "polite", "dynamic"),
        ("paper", "guessing", "static"),
        ("paper", "guessing", "dynamic"),
    ]
    for a, b in zip(parallel.runs, serial.runs, strict=True):
        assert a["tables"] == b["tables"]
        assert [e["ground_truth_accuracy"] for e in a["timeline"]] == [
            e["ground_truth_accuracy"] for e in b["timeline"]
        ]
    assert len(seen) == 6
    for teacher in ("polite", "guessing"):
        prepared = seen.index(f"demonstrations: {teacher} (paper)")
        assert all(
            seen.index(f"lifelong: paper {teacher} {v}") > prepared for v in ("static", "dynamic")
        )


def test_command_runs_and_writes(tmp_path: Path) -> None:
    result = CliRunner().invoke(
        app,
        [
            "paper",
            "--out",
            str(tmp_path),
            "--dialogs",
            "20",
            "--every",
            "10",
            "--horizon",
            "10",
            "--teachers",
            "guessing",
            "--users",
            "chatter,passive",
            "--changes",
            "10",
            "--table-dialogs",
            "1,20",
            "--jobs",
            "1",
            "--quick",
        ],
    )
    assert result.exit_code == 0, result.output
    assert (tmp_path / "table3.csv").exists() and (tmp_path / "fig5.png").exists()


def test_command_runs_a_protocol_with_an_ablation_row(tmp_path: Path) -> None:
    args = ["paper", "--out", str(tmp_path), "--dialogs", "10", "--every", "10"]
    args += ["--horizon", "10", "--teachers", "polite", "--users", "passive", "--changes", ""]
    args += ["--table-dialogs", "1,10", "--jobs", "1", "--quick"]
    args += ["--protocol", "service", "--ablation", "anchored_prior"]
    result = CliRunner().invoke(app, args)
    assert result.exit_code == 0, result.output
    results = json.loads((tmp_path / "results.json").read_text())
    assert results["protocol"] == "service"
    assert {r["protocol"] for r in read_csv(tmp_path / "table3.csv")} == {
        "service",
        "anchored_prior",
    }
    assert [r["protocol"] for r in read_csv(tmp_path / "ablations.csv")] == [
        "service",
        "anchored_prior",
    ]


def test_command_refuses_an_unknown_protocol(tmp_path: Path) -> None:
    result = CliRunner().invoke(app, ["paper", "--out", str(tmp_path), "--protocol", "magic"])
    assert result.exit_code != 0
    assert "unknown addition 'magic'" in result.output


def fake_result(tables: dict[str, dict[str, tuple[float, float, int]]]) -> ExperimentResult:
    per_act = {
        dialog: {
            "per_act": {
                a: {"precision": p, "recall": r, "support": n} for a, (p, r, n) in acts.items()
            }
        }
        for dialog, acts in tables.items()
    }
    run = {
        "protocol": "paper",
        "teacher": "polite",
        "variant": "dynamic",
        "tables": per_act,
        "timeline": [],
    }
    return ExperimentResult(config=ExperimentConfig(), preparations={}, runs=[run])


def test_table3_check_states_each_checkpoint() -> None:
    perfect = {"present": (1.0, 1.0, 50), "end": (1.0, 1.0, 20)}
    one_weak_act = {**perfect, "respond_on-topic": (0.83, 0.83, 6)}
    low_mean = {"present": (0.99, 1.0, 50), "end": (0.97, 1.0, 20)}  # mean P 0.98 < 0.985
    check = table3_check(fake_result({"100": perfect, "300": one_weak_act, "500": low_mean}))
    assert [c["dialog"] for c in check] == [100, 300, 500]
    assert [c["met"] for c in check] == [True, False, False]
    assert [b["act"] for b in check[1]["below_floor"]] == ["respond_on-topic"]
    assert check[2]["below_floor"] == [] and check[2]["mean_precision"] < 0.985
    assert check[2]["paper_mean_precision"] == pytest.approx(paper_means()[500][0])
    text = "\n".join(check_markdown(check))
    assert text.count("**yes**") == 1 and text.count("**no**") == 2
    assert "respond_on-topic (0.83/0.83, 6)" in text


def test_table3_check_without_the_checkpoints(outputs: Path) -> None:
    results = json.loads((outputs / "results.json").read_text())
    assert [c["met"] for c in results["table3_check"]] == [None, None, None]
    assert (
        "## Table 3 check — polite, dynamic, protocol `paper`"
        in (outputs / "report.md").read_text()
    )


def test_fig5_scores_the_recorded_labels_the_static_variant_reproduces(outputs: Path) -> None:
    # The recorded labels were given on beliefs under the hand-crafted θ, which the static
    # variant keeps: the teacher's own decisions on its beliefs agree with them exactly.
    # Under a learned θ they need not (the report shows this ceiling beside Fig. 5).
    results = json.loads((outputs / "results.json").read_text())
    for run in results["runs"]:
        agreement = [v for p in run["timeline"] for v in p["teacher_agreement"].values()]
        if run["variant"] == "static":
            assert agreement == [1.0] * len(agreement)
        else:
            assert all(0.0 <= v <= 1.0 for v in agreement) and min(agreement) < 1.0
