"""The experiment's protocols: what each row trains on, and what the report says about it.

One tiny experiment with four rows (the paper's protocol, D_T joined, every addition
layered, the service's configuration) runs with every lifelong retraining spied on, so
the tests below check what a classifier was actually given.
"""

from __future__ import annotations

import csv
from collections.abc import Iterator, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import pytest

import ozmimic.learning.lifelong as lifelong
import ozmimic.sim.experiment as experiment
from ozmimic.learning.config import SERVICE_LEARNING, LearningConfig
from ozmimic.learning.dataset import LabeledDialog
from ozmimic.learning.retrain import RetrainConfig
from ozmimic.policy import ImitationPolicy
from ozmimic.sim.disclosure import deviations, deviations_markdown, protocol_deviations
from ozmimic.sim.experiment import ExperimentConfig, ExperimentResult, run_experiment
from ozmimic.sim.passes import pass_summary, seed_set, wilson_interval
from ozmimic.sim.protocols import (
    ADDITION_NAMES,
    PAPER,
    PAPER_LEARNING,
    PROTOCOLS,
    human_could_label,
    protocol_named,
)
from ozmimic.sim.report import ablation_rows, write_report

ROWS = ("paper", "teacher_dataset", "layered:derived_features", "service")
TINY = ExperimentConfig(
    teachers=("polite",),
    n_dialogs=20,
    dialogs_per_iteration=10,
    horizon=10,
    user_types=("interested", "passive"),
    changes=(10,),
    table_dialogs=(1, 20),
    demo_dialogs_per_user=2,
    demo_sampled_per_round=10,
    demo_rounds=1,
    table_folds=3,
    em_max_iter=5,
    n_jobs=1,
    protocols=tuple(PROTOCOLS[name] for name in ROWS),
)


@dataclass
class Retraining:
    """One lifelong retraining as the classifier saw it."""

    protocol: str
    variant: str
    config: RetrainConfig
    window: list[LabeledDialog]
    augmented: list[LabeledDialog] = field(default_factory=list)
    fitted_rows: int = 0
    window_rows: int = 0


@dataclass
class Run:
    result: ExperimentResult
    out: Path
    retrainings: list[Retraining]
    preps: dict[str, dict[str, Any]]  # protocol -> the demonstrations it ran with
    learning_given: dict[str, list[LearningConfig]]  # protocol -> from_learning's argument


@pytest.fixture(scope="module")
def run(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Run]:
    retrainings: list[Retraining] = []
    preps: dict[str, dict[str, Any]] = {}
    given: dict[str, list[LearningConfig]] = {}
    current: dict[str, str] = {}
    real_variant, real_retrain = experiment.run_variant, lifelong.retrain
    real_fit, real_from = ImitationPolicy.fit, RetrainConfig.from_learning.__func__  # type: ignore[attr-defined]

    def run_variant(prep: dict[str, Any], protocol: Any, variant: str, config: Any) -> Any:
        current.update(protocol=protocol.name, variant=variant)
        preps[protocol.name] = prep
        return real_variant(prep, protocol, variant, config)

    def from_learning(cls: Any, learning: LearningConfig, *args: Any, **kwargs: Any) -> Any:
        if "protocol" in current:
            given.setdefault(current["protocol"], []).append(learning)
        return real_from(cls, learning, *args, **kwargs)

    def retrain(dialogs: Sequence[LabeledDialog], base: Any, config: RetrainConfig) -> Any:
        record = Retraining(current["protocol"], current["variant"], config, list(dialogs))
        spied = config
        if config.augment is not None:
            augment = config.augment

            def recorded(model: Any) -> Any:
                out = list(augment(model))
                record.augmented += out
                return out

            spied = replace(config, augment=recorded)
        retrainings.append(record)
        result = real_retrain(dialogs, base, spied)
        record.window_rows = len(result.dataset)
        return result

    def fit(self: ImitationPolicy, X: Any, y: Any, *args: Any, **kwargs: Any) -> Any:
        if retrainings and retrainings[-1].fitted_rows == 0:
            retrainings[-1].fitted_rows = len(y)
        return real_fit(self, X, y, *args, **kwargs)

    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(experiment, "run_variant", run_variant)
        mp.setattr(lifelong, "retrain", retrain)
        mp.setattr(RetrainConfig, "from_learning", classmethod(from_learning))
        mp.setattr(ImitationPolicy, "fit", fit)
        result = run_experiment(TINY)
    out = tmp_path_factory.mktemp("protocols")
    write_report(result, out)
    yield Run(result, out, retrainings, preps, given)


def same_dialog(a: LabeledDialog, b: LabeledDialog) -> bool:
    return a.acts == b.acts and a.evidence == b.evidence


def ground_truth(prep: dict[str, Any]) -> list[LabeledDialog]:
    return [d for subset in prep["ground_truth"].values() for d in subset]


@pytest.mark.slow
def test_every_row_ran_both_variants(run: Run) -> None:
    ran = {(r.protocol, r.variant) for r in run.retrainings}
    assert ran == {(p, v) for p in ROWS for v in ("static", "dynamic")}


@pytest.mark.slow
def test_no_fig5_ground_truth_dialog_is_in_any_lifelong_training_set(run: Run) -> None:
    trained_on_dt = 0
    for retraining in run.retrainings:
        truth = ground_truth(run.preps[retraining.protocol])
        assert len(truth) == 4  # 2 recorded dialogs per user type
        for dialog in [*retraining.window, *retraining.augmented]:
            assert not any(same_dialog(dialog, g) for g in truth)
        teacher_dataset = run.preps[retraining.protocol]["teacher_dataset"]
        trained_on_dt += sum(
            any(same_dialog(d, t) for t in teacher_dataset) for d in retraining.augmented
        )
    # Not vacuous: the rows that join D_T did train on it.
    assert trained_on_dt > 0


@pytest.mark.slow
def test_the_paper_protocols_classifier_never_sees_the_teacher_dataset(run: Run) -> None:
    paper = [r for r in run.retrainings if r.protocol == "paper"]
    assert len(paper) == 4  # 2 retrainings × 2 variants
    for retraining in paper:
        prep = run.preps["paper"]
        demonstrations = [*prep["teacher_dataset"], *ground_truth(prep)]
        assert retraining.config.augment is None and not retraining.augmented
        assert not retraining.config.teacher_queries and retraining.config.relabel is None
        assert not any(same_dialog(d, t) for d in retraining.window for t in demonstrations)
        # The classifier is fitted on the window's labelled turns and nothing else.
        assert retraining.fitted_rows == retraining.window_rows > 0
        assert len(retraining.window) <= TINY.horizon
    # Positive control: with D_T joined, the classifier gets more rows than the window.
    joined = [r for r in run.retrainings if r.protocol == "teacher_dataset"]
    assert all(r.fitted_rows > r.window_rows for r in joined)


@pytest.mark.slow
def test_the_service_row_is_built_from_service_learning_itself(run: Run) -> None:
    assert PROTOCOLS["service"].learning is SERVICE_LEARNING
    assert run.learning_given["service"]
    assert all(learning is SERVICE_LEARNING for learning in run.learning_given["service"])
    expected = RetrainConfig.from_learning(SERVICE_LEARNING)
    for retraining in (r for r in run.retrainings if r.protocol == "service"):
        config = retraining.config
        assert config.candidates == SERVICE_LEARNING.candidates
        assert config.cv == SERVICE_LEARNING.cv
        for name in ("group_folds", "calibrate", "pairing", "em_prior", "em_prior_strength"):
            assert getattr(config, name) == getattr(expected, name), name
        assert config.relabel is None and config.augment is None
        assert not config.teacher_queries
        assert config.learn_model == (retraining.variant == "dynamic")


def read_csv(path: Path) -> list[dict[str, str]]:
    with path.open() as fh:
        return list(csv.DictReader(fh))


@pytest.mark.slow
def test_the_protocol_column_names_every_row(run: Run) -> None:
    for name in ("table3.csv", "fig5.csv", "ablations.csv"):
        rows = read_csv(run.out / name)
        assert next(iter(rows[0])) == "protocol", name
        assert {r["protocol"] for r in rows} == set(ROWS), name
    assert [r["protocol"] for r in read_csv(run.out / "ablations.csv")] == list(ROWS)


@pytest.mark.slow
def test_ablation_rows_count_the_teacher_labels(run: Run) -> None:
    rows = {r["protocol"]: r for r in ablation_rows(run.result)}
    paper, joined = rows["paper"], rows["teacher_dataset"]
    everything, service = rows["layered:derived_features"], rows["service"]
    assert paper["teacher_calls"] == 0 and paper["other_rows"] == 0
    assert paper["human_wizard_could_label"] == "yes"
    assert joined["teacher_calls"] == 0 and joined["other_rows"] > 0
    assert joined["human_wizard_could_label"] == "yes"
    # sampled dialogs (≥ 80 acts), relabels and queries: the teacher asked many times
    assert everything["query_rows"] > 0 and everything["teacher_calls"] > 80
    assert everything["human_wizard_could_label"] == (
        "no (sampled_dialogs, boundary_queries, relabel)"
    )
    assert service["teacher_calls"] == 0 and service["human_wizard_could_label"] == "yes"
    for row in rows.values():
        assert set(row) >= {"mean_precision@20", "check@100", "passive_dynamic", "cpu_seconds"}


@pytest.mark.slow
def test_report_opens_with_the_deviations_generated_from_the_settings(run: Run) -> None:
    report = (run.out / "report.md").read_text().splitlines()
    headings = [line for line in report if line.startswith("## ")]
    assert headings[0] == "## How this run differs from the paper"
    section = deviations_markdown(TINY)
    start = report.index(section[0])
    assert report[start : start + len(section)] == section
    text = "\n".join(section)
    assert "| world | lifetime |" in text and "20 dialogs, E = 10, H = 10" in text
    assert "`layered:derived_features`" in text and "boundary_queries" in text


def test_deviations_follow_the_settings() -> None:
    default = ExperimentConfig()
    found = {d.setting: d for d in deviations(default)}
    # The paper's protocol on the paper's lifetime: no learner, data or prior deviation.
    assert not set(found) & {"classifier", "features", "teacher_dataset"}
    assert found["EM"].kind == "not stated in the paper"
    assert "lifetime" not in found and found["labels"].kind == "not stated in the paper"
    relabelled = {d.setting: d for d in protocol_deviations(PROTOCOLS["relabel"])}
    assert relabelled["labels"].kind == "differs"
    shorter = {d.setting: d for d in deviations(replace(default, horizon=60))}
    assert "H = 60" in shorter["lifetime"].ours
    static = {d.setting: d for d in deviations(replace(default, static_model="theta0"))}
    assert static["static variant"].kind == "differs"
    service = {d.setting: d.ours for d in protocol_deviations(PROTOCOLS["service"])}
    assert service["classifier"].startswith("chosen among linear_svm, random_forest")
    assert "θ₀" in service["EM"] and "service gates" in service
    paper = protocol_deviations(PAPER)
    for name in ADDITION_NAMES:  # each addition alone shows up as a deviation
        new = [d for d in protocol_deviations(PROTOCOLS[name]) if d not in paper]
        assert any(d.kind == "differs" for d in new), name


def test_the_readme_lists_the_paper_protocols_deviations() -> None:
    readme = (Path(__file__).parents[3] / "README.md").read_text().splitlines()
    section = deviations_markdown(ExperimentConfig())
    table = [line for line in section if line.startswith("| ")]
    assert len(table) > 5
    missing = [line for line in table if line not in readme]
    assert not missing, "README's deviation list is stale; regenerate it:\n" + "\n".join(missing)


def test_rows_switch_on_their_additions() -> None:
    assert PAPER.learning is PAPER_LEARNING and not PAPER.needs_scripted_teacher
    assert PAPER_LEARNING.candidates == ("linear_svm",) and PAPER_LEARNING.pairing == "shown"
    assert not PAPER_LEARNING.derived_features and PAPER_LEARNING.em_prior == "current"
    assert PROTOCOLS["teacher_dataset"].teacher_dataset
    assert PROTOCOLS["sampled_dialogs"].sampled_dialogs == 80
    assert PROTOCOLS["anchored_prior"].learning.em_prior == "anchored"
    assert PROTOCOLS["boundary_queries"].boundary_queries
    assert "random_forest" in PROTOCOLS["nonlinear_learner"].learning.candidates
    assert PROTOCOLS["relabel"].relabel
    assert PROTOCOLS["derived_features"].learning.derived_features
    for k, name in enumerate(ADDITION_NAMES[1:], start=2):
        assert PROTOCOLS[f"layered:{name}"].additions == ADDITION_NAMES[:k]
    everything = protocol_named("layered:derived_features")
    assert everything.teacher_dataset and everything.relabel and everything.boundary_queries
    assert human_could_label(PROTOCOLS["anchored_prior"]) == "yes"
    assert human_could_label(PROTOCOLS["relabel"]) == "no (relabel)"
    with pytest.raises(ValueError, match="unknown addition"):
        protocol_named("magic")


def test_wilson_interval() -> None:
    low, high = wilson_interval(10, 20)
    assert low == pytest.approx(0.2993, abs=1e-4) and high == pytest.approx(0.7007, abs=1e-4)
    assert wilson_interval(0, 20)[0] == 0.0
    assert wilson_interval(0, 20)[1] == pytest.approx(0.1611, abs=1e-4)
    assert wilson_interval(20, 20) == (pytest.approx(0.8389, abs=1e-4), 1.0)
    summary = pass_summary(
        [
            {"protocol": "paper", "seed": 1000, "met@100": True, "met@300": False, "met@500": True},
            {"protocol": "paper", "seed": 1001, "met@100": True, "met@300": True, "met@500": True},
        ]
    )
    assert summary["@100"]["passed"] == 2 and summary["@300"]["passed"] == 1
    assert summary["all_three"]["passed"] == 1 and summary["checkpoints"]["total"] == 6
    assert summary["seed_set"] == "report"
    assert seed_set(range(5)) == "tuning" and seed_set([3, 1000]) == "other"
