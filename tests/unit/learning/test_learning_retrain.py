"""retrain(): the step the service runs on recorded dialogs."""

from __future__ import annotations

import json

import numpy as np
import pytest
from tests.fixtures.dialogs import polite_dialogs

from ozmimic.belief import BeliefTracker, DialogModel
from ozmimic.learning.dataset import LabeledDialog, build_dataset
from ozmimic.learning.retrain import NotEnoughDataError, RetrainConfig, retrain
from ozmimic.policy import ImitationPolicy


@pytest.fixture(scope="module")
def recorded() -> tuple[DialogModel, list[LabeledDialog]]:
    return polite_dialogs(seed=11, n_dialogs=40)


def test_retrain_learns_theta_and_a_policy_with_json_metrics(
    recorded: tuple[DialogModel, list[LabeledDialog]],
) -> None:
    model, dialogs = recorded
    result = retrain(dialogs, model, RetrainConfig(em_max_iter=10))
    assert result.model != model
    assert isinstance(result.policy, ImitationPolicy)
    metrics = json.loads(json.dumps(result.metrics))
    assert metrics["n_dialogs"] == 40
    assert metrics["n_examples"] == sum(len(d) for d in dialogs)
    assert metrics["estimator"] in ("linear_svm", "decision_tree")
    per_act = metrics["cv"]["per_act"]
    assert set(per_act) == set(metrics["classes"])
    assert sum(cell["support"] for cell in per_act.values()) == metrics["n_examples"]
    assert np.sum(metrics["cv"]["confusion_matrix"]) == metrics["n_examples"]
    assert 0.8 < metrics["accuracy"] <= 1.0
    assert metrics["timings"]["total_seconds"] > 0
    # the policy acts on the new θ's beliefs and imitates the recorded labels
    data = build_dataset(BeliefTracker(result.model), dialogs)
    assert np.mean(result.policy.predict(data.X) == data.y) > 0.9


def test_excluded_and_unlabeled_turns_are_not_trained_on(
    recorded: tuple[DialogModel, list[LabeledDialog]],
) -> None:
    model, dialogs = recorded
    edited = [
        LabeledDialog(
            acts=d.acts,
            evidence=d.evidence,
            labels=[None if t % 2 else lab for t, lab in enumerate(d.labels)],
            excluded=[t == 0 for t in range(len(d))],
        )
        for d in dialogs
    ]
    result = retrain(edited, model, RetrainConfig(learn_model=False))
    expected = sum(1 for d in dialogs for t in range(len(d)) if t % 2 == 0 and t != 0)
    assert result.metrics["n_examples"] == expected
    assert result.model == model  # static: θ kept


def test_horizon_uses_the_last_dialogs(recorded: tuple[DialogModel, list[LabeledDialog]]) -> None:
    model, dialogs = recorded
    result = retrain(dialogs, model, RetrainConfig(learn_model=False, horizon=10))
    assert result.metrics["n_dialogs"] == 10
    assert result.metrics["n_examples"] == sum(len(d) for d in dialogs[-10:])


def test_no_labels_is_a_clear_error(recorded: tuple[DialogModel, list[LabeledDialog]]) -> None:
    model, dialogs = recorded
    unlabeled = [LabeledDialog(d.acts, d.evidence, [None] * len(d)) for d in dialogs[:3]]
    with pytest.raises(NotEnoughDataError):
        retrain(unlabeled, model, RetrainConfig(learn_model=False))


def test_lengths_must_agree() -> None:
    with pytest.raises(ValueError, match="lengths differ"):
        LabeledDialog(acts=["present"], evidence=[], labels=["present"])


def test_cross_validated_metrics_grouped_by_dialog() -> None:
    """No turn is scored by a model that saw a turn of its dialog.

    Each synthetic dialog has one label, drawn at random, and turns that are near copies
    of each other and of nothing else: a model that trained on a turn's neighbours knows
    its label, one that did not can only guess. Ungrouped folds leak (accuracy ~1);
    grouped folds do not (accuracy ~0.5).
    """
    from ozmimic.learning.evaluation import cross_validated_metrics

    rng = np.random.default_rng(0)
    n_dialogs, turns = 40, 6
    labels = rng.permutation(["offer_more", "end"] * (n_dialogs // 2))
    centres = rng.normal(size=(n_dialogs, 8))
    X = np.repeat(centres, turns, axis=0) + rng.normal(scale=1e-3, size=(n_dialogs * turns, 8))
    y = np.repeat(labels, turns)
    groups = np.repeat(np.arange(n_dialogs), turns)
    policy = ImitationPolicy(estimator="decision_tree").fit(X, y)
    leaky = cross_validated_metrics(policy, X, y, folds=5, random_state=0)
    grouped = cross_validated_metrics(policy, X, y, folds=5, random_state=0, groups=groups)
    assert leaky is not None and grouped is not None
    assert leaky["accuracy"] > 0.95
    assert grouped["accuracy"] < 0.75
    assert sum(c["support"] for c in grouped["per_act"].values()) == y.size
