"""The paper's experiment end to end, on a small setting; and its command."""

from __future__ import annotations

import csv
import json
from dataclasses import replace
from pathlib import Path

import pytest
from typer.testing import CliRunner

from ozmimic.experiment_cli import app
from ozmimic.sim.experiment import ExperimentConfig, ExperimentResult, run_experiment
from ozmimic.sim.report import (
    PAPER_TABLE3,
    check_markdown,
    paper_means,
    table3_check,
    write_report,
)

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
    oracle_dialogs=15,
    sampled_dialogs=10,
    table_folds=3,
    em_max_iter=10,
    n_jobs=1,
)


@pytest.fixture(scope="module")
def outputs(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("experiment")
    write_report(run_experiment(SMALL), out)
    return out


def read_csv(path: Path) -> list[dict[str, str]]:
    with path.open() as fh:
        return list(csv.DictReader(fh))


def test_writes_every_output(outputs: Path) -> None:
    for name in ("table3.csv", "report.md", "fig4.png", "fig5.png", "fig5.csv", "results.json"):
        assert (outputs / name).stat().st_size > 0, name
    assert (outputs / "fig4.png").read_bytes()[:4] == b"\x89PNG"


def test_table3_has_the_columns_and_held_out_numbers(outputs: Path) -> None:
    rows = read_csv(outputs / "table3.csv")
    assert list(rows[0]) == [
        "teacher",
        "variant",
        "dialog",
        "act",
        "precision",
        "recall",
        "support",
    ]
    assert {r["variant"] for r in rows} == {"static", "dynamic"}
    assert {int(r["dialog"]) for r in rows} == {1, 20, 40}
    for r in rows:
        assert 0.0 <= float(r["precision"]) <= 1.0 and 0.0 <= float(r["recall"]) <= 1.0
        assert int(r["support"]) > 0


def test_fig5_csv_covers_the_subsets_over_the_lifetime(outputs: Path) -> None:
    rows = read_csv(outputs / "fig5.csv")
    assert list(rows[0]) == ["teacher", "variant", "dialog", "subset", "accuracy"]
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
    # the teacher was queried next to its boundaries at every retraining, by default
    assert results["settings"]["teacher_queries"] is True
    for run in results["runs"]:
        assert all(entry["n_teacher_queries"] > 0 for entry in run["timeline"][1:])


def test_report_puts_the_paper_beside_ours(outputs: Path) -> None:
    report = (outputs / "report.md").read_text()
    assert "## Table 3 — polite, dynamic" in report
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
    assert [(r["teacher"], r["variant"]) for r in parallel.runs] == [
        ("polite", "static"),
        ("polite", "dynamic"),
        ("guessing", "static"),
        ("guessing", "dynamic"),
    ]
    for a, b in zip(parallel.runs, serial.runs, strict=True):
        assert a["tables"] == b["tables"]
        assert [e["ground_truth_accuracy"] for e in a["timeline"]] == [
            e["ground_truth_accuracy"] for e in b["timeline"]
        ]
    assert len(seen) == 6
    for teacher in ("polite", "guessing"):
        prepared = seen.index(f"demonstrations: {teacher}")
        assert all(seen.index(f"lifelong: {teacher} {v}") > prepared for v in ("static", "dynamic"))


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


def test_command_runs_without_teacher_queries(tmp_path: Path) -> None:
    args = ["paper", "--out", str(tmp_path), "--dialogs", "10", "--every", "10"]
    args += ["--horizon", "10", "--teachers", "polite", "--users", "passive", "--changes", ""]
    args += ["--table-dialogs", "1,10", "--jobs", "1", "--quick", "--no-teacher-queries"]
    result = CliRunner().invoke(app, args)
    assert result.exit_code == 0, result.output
    results = json.loads((tmp_path / "results.json").read_text())
    assert results["settings"]["teacher_queries"] is False
    for run in results["runs"]:
        assert [entry["n_teacher_queries"] for entry in run["timeline"][1:]] == [0]


def fake_result(tables: dict[str, dict[str, tuple[float, float, int]]]) -> ExperimentResult:
    per_act = {
        dialog: {
            "per_act": {
                a: {"precision": p, "recall": r, "support": n} for a, (p, r, n) in acts.items()
            }
        }
        for dialog, acts in tables.items()
    }
    run = {"teacher": "polite", "variant": "dynamic", "tables": per_act, "timeline": []}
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
    assert "## Table 3 check — polite, dynamic" in (outputs / "report.md").read_text()
