"""The imitation policy on plain arrays: fitting, calibration, rare acts, save/load."""

from __future__ import annotations

import json

import numpy as np
import pytest

from ozmimic.policy import ImitationPolicy
from ozmimic.policy.features import DerivedFeatures


def threshold_data(n: int = 600, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """A teacher-like rule: thresholds on two features combined with a one-hot flag."""
    rng = np.random.default_rng(seed)
    X = rng.random((n, 6))
    X[:, 2] = rng.random(n) < 0.3  # "previous act was respond"
    y = np.where(
        X[:, 0] >= 0.7,
        np.where(X[:, 2] == 1, "resume_present", "present"),
        np.where(X[:, 0] >= 0.35, "offer_more", "end"),
    )
    return X, y


@pytest.mark.parametrize(
    "estimator", ["linear_svm", "decision_tree", "random_forest", "gradient_boosting"]
)
def test_round_trip_through_json_gives_identical_predictions(estimator: str) -> None:
    X, y = threshold_data(300)
    policy = ImitationPolicy(estimator=estimator, random_state=0).fit(X, y)
    restored = ImitationPolicy.from_dict(json.loads(json.dumps(policy.to_dict())))
    X_new, _ = threshold_data(200, seed=1)
    assert np.array_equal(policy.predict_proba(X_new), restored.predict_proba(X_new))
    assert np.array_equal(policy.predict(X_new), restored.predict(X_new))
    assert restored.rank(X_new[0], k=3) == policy.rank(X_new[0], k=3)


def test_saved_state_is_plain_json() -> None:
    X, y = threshold_data(200)
    d = ImitationPolicy().fit(X, y).to_dict()
    text = json.dumps(d)  # raises on numpy scalars/arrays or pickled blobs
    assert "pickle" not in text and d["model"]["kind"] in ("linear", "tree")


def rare_act_threshold_data(n: int = 1500, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """Five acts by thresholds on single features, one of them rare (~1%: fewer examples
    than a boosting leaf's minimum of 20), as the teachers' ask_repeat is in a window."""
    rng = np.random.default_rng(seed)
    X = rng.random((n, 4))
    y = np.full(n, 3, dtype=np.int64)
    y[X[:, 1] < 0.3] = 1
    y[X[:, 2] > 0.5] = 2
    y[X[:, 0] > 0.8] = 0
    y[X[:, 3] > 0.99] = 4
    return X, y


@pytest.mark.slow
@pytest.mark.parametrize("n_classes", [2, 5])
def test_compiled_boosting_equals_the_fitted_scikit_learn_model(n_classes: int) -> None:
    from threadpoolctl import threadpool_limits

    from ozmimic.policy.estimators import (
        compile_hist_gradient_boosting,
        hist_gradient_boosting,
    )

    X, y = rare_act_threshold_data()
    if n_classes == 2:
        y = (y == 2).astype(np.int64)
    with threadpool_limits(limits=1, user_api="openmp"):
        hgb = hist_gradient_boosting(random_state=0).fit(X, y)
    model = compile_hist_gradient_boosting(hgb)
    X_new, _ = rare_act_threshold_data(500, seed=1)
    for data in (X, X_new):
        proba = model.predict_proba(data)
        assert proba.shape == (data.shape[0], n_classes)
        assert np.allclose(proba, hgb.predict_proba(data), rtol=0, atol=1e-12)
        assert np.array_equal(proba.argmax(axis=1), hgb.predict(data))


@pytest.mark.slow
def test_gradient_boosting_fits_thresholds_with_a_rare_act() -> None:
    # Unregularised Newton leaf values (-G/H with H ~ 0 for the rare act's examples)
    # made the logits diverge here: training accuracy 0.6-0.85 instead of 1.
    from ozmimic.policy.estimators import fit_gradient_boosting

    for seed in range(3):
        X, y = rare_act_threshold_data(seed=seed)
        model = fit_gradient_boosting(X, y, 5, random_state=0)
        proba = model.predict_proba(X)
        assert np.mean(proba.argmax(axis=1) == y) > 0.99
        assert np.abs(model.raw(X)).max() < 50.0
        X_new, y_new = rare_act_threshold_data(1000, seed=seed + 10)
        assert np.mean(model.predict_proba(X_new).argmax(axis=1) == y_new) > 0.95


def test_auto_prefers_the_tree_on_threshold_rules_and_imitates_well() -> None:
    X, y = threshold_data(600)
    policy = ImitationPolicy(estimator="auto").fit(X, y)
    assert set(policy.cv_scores_) == {"linear_svm", "decision_tree"}
    assert policy.estimator_ == "decision_tree"
    assert policy.cv_scores_["decision_tree"] > policy.cv_scores_["linear_svm"]
    X_new, y_new = threshold_data(400, seed=5)
    assert np.mean(policy.predict(X_new) == y_new) > 0.95


def test_probabilities_are_distributions_and_rank_is_sorted() -> None:
    X, y = threshold_data(300)
    for estimator in ("linear_svm", "decision_tree"):
        policy = ImitationPolicy(estimator=estimator).fit(X, y)
        p = policy.predict_proba(X)
        assert p.shape == (len(X), len(policy.classes_))
        assert np.allclose(p.sum(axis=1), 1.0) and (p >= 0).all()
        ranking = policy.rank(X[0], k=3)
        assert len(ranking) == 3
        assert [r[1] for r in ranking] == sorted((r[1] for r in ranking), reverse=True)
        assert ranking[0][0] == policy.predict(X[:1])[0]


def test_linear_probabilities_are_calibrated_not_overconfident() -> None:
    # Labels with 20% noise: a calibrated model cannot be ~100% sure of most points.
    rng = np.random.default_rng(3)
    X = rng.random((800, 2))
    y = np.where(X[:, 0] > 0.5, "a", "b")
    flip = rng.random(800) < 0.2
    y[flip] = np.where(y[flip] == "a", "b", "a")
    policy = ImitationPolicy(estimator="linear_svm").fit(X, y)
    confidence = policy.predict_proba(X).max(axis=1)
    accuracy = np.mean(policy.predict(X) == y)
    assert abs(confidence.mean() - accuracy) < 0.08


def test_single_act_dataset_gives_a_constant_policy() -> None:
    X = np.random.default_rng(0).random((10, 3))
    policy = ImitationPolicy().fit(X, ["present"] * 10)
    assert list(policy.predict(X[:3])) == ["present"] * 3
    assert policy.rank(X[0], k=3) == [("present", 1.0)]
    restored = ImitationPolicy.from_dict(json.loads(json.dumps(policy.to_dict())))
    assert restored.rank(X[1]) == [("present", 1.0)]


def test_rare_and_absent_acts() -> None:
    X, y = threshold_data(300)
    y = y.copy()
    y[0] = "ask_repeat"  # a single example: must not crash cross-validation
    policy = ImitationPolicy().fit(X, y)
    assert "ask_repeat" in policy.classes_
    # acts never used by the teacher are never suggested
    assert set(policy.predict(np.random.default_rng(9).random((500, 6)))) <= set(y)
    assert "respond_off-topic" not in [a for a, _ in policy.rank(X[1], k=10)]


def test_tiny_datasets_do_not_crash() -> None:
    X = np.array([[0.1], [0.9], [0.8]])
    policy = ImitationPolicy().fit(X, ["end", "present", "present"])
    assert policy.predict([[0.95]])[0] in ("end", "present")
    assert policy.cv_predictions_ is None  # too small to cross-validate


def test_derived_features_are_used_and_saved() -> None:
    X, y = threshold_data(300)
    derived = DerivedFeatures(max_blocks=((0, 1),), sum_groups=((2, 3),), names=("m", "s"))
    policy = ImitationPolicy(estimator="decision_tree", derived=derived).fit(X, y)
    restored = ImitationPolicy.from_dict(json.loads(json.dumps(policy.to_dict())))
    assert restored.derived == derived
    assert np.array_equal(policy.predict_proba(X), restored.predict_proba(X))
    with pytest.raises(ValueError, match="expected 6 features"):
        policy.predict(X[:, :5])


def test_unknown_estimator_is_refused() -> None:
    X, y = threshold_data(50)
    with pytest.raises(ValueError, match="unknown estimator"):
        ImitationPolicy(estimator="magic").fit(X, y)


@pytest.mark.parametrize("estimator", ["decision_tree", "random_forest"])
def test_one_row_predictions_equal_batch_predictions(estimator: str) -> None:
    X, y = threshold_data(400)
    policy = ImitationPolicy(estimator=estimator).fit(X, y)
    rows = np.vstack([policy.predict_proba(X[i]) for i in range(100)])
    assert np.array_equal(rows, policy.predict_proba(X[:100]))


def test_grouped_folds_keep_each_group_whole_and_cover_every_row_once() -> None:
    from ozmimic.policy.imitation import grouped_stratified_folds

    rng = np.random.default_rng(3)
    groups = np.repeat(np.arange(30), rng.integers(2, 9, size=30))
    y = rng.integers(0, 4, size=groups.size).astype(np.int64)
    y[groups == 7] = 4  # a rare act, all in one dialog
    folds = grouped_stratified_folds(y, groups, 10, random_state=0)
    assert len(folds) == 10
    tested = np.concatenate([te for _, te in folds])
    assert np.array_equal(np.sort(tested), np.arange(y.size))
    for train, test in folds:
        assert not set(groups[train]) & set(groups[test])
        assert train.size + test.size == y.size


def test_grouped_folds_need_two_groups() -> None:
    from ozmimic.policy.imitation import grouped_stratified_folds

    y = np.array([0, 1, 0, 1], dtype=np.int64)
    assert grouped_stratified_folds(y, np.zeros(4), 10, random_state=0) == []
    assert len(grouped_stratified_folds(y, np.array([0, 0, 1, 1]), 10, random_state=0)) == 2


def test_model_selection_grouped_by_dialog_scores_candidates_on_unseen_dialogs() -> None:
    """Each dialog's turns look alike and its act is arbitrary: folds over turns let a
    model score by memorising a dialog it has seen, folds grouped by dialog cannot."""
    rng = np.random.default_rng(0)
    n_dialogs, turns = 30, 6
    centres = rng.normal(size=(n_dialogs, 4))
    X = np.repeat(centres, turns, axis=0) + rng.normal(scale=0.01, size=(n_dialogs * turns, 4))
    acts = rng.choice(["present", "offer_more", "end"], size=n_dialogs)
    y = np.repeat(acts, turns)
    groups = np.repeat(np.arange(n_dialogs), turns)
    by_turn = ImitationPolicy(estimator="random_forest", cv=3).fit(X, y)
    by_dialog = ImitationPolicy(estimator="random_forest", cv=3).fit(X, y, groups=groups)
    assert by_turn.cv_scores_["random_forest"] > 0.9
    assert by_dialog.cv_scores_["random_forest"] < 0.6
    with pytest.raises(ValueError, match="groups"):
        ImitationPolicy(estimator="linear_svm").fit(X, y, groups=groups[:-1])


def test_calibration_tempers_an_over_sure_forest_and_survives_a_round_trip() -> None:
    rng = np.random.default_rng(1)
    X = rng.normal(size=(300, 3))
    # noisy labels: no estimator can be right much more than ~75% of the time
    clean = np.where(X[:, 0] > 0, "present", "end")
    flip = rng.random(300) < 0.25
    y = np.where(flip, np.where(clean == "present", "end", "present"), clean)
    raw = ImitationPolicy(estimator="random_forest", cv=3).fit(X, y)
    tempered = ImitationPolicy(estimator="random_forest", cv=3, calibrate=True).fit(X, y)
    test = rng.normal(size=(200, 3))
    assert (
        tempered.predict_proba(test).max(axis=1).mean() < raw.predict_proba(test).max(axis=1).mean()
    )
    assert np.array_equal(
        tempered.predict(test), raw.predict(test)
    )  # a temperature keeps the order
    again = ImitationPolicy.from_dict(tempered.to_dict())
    assert again.calibrate and np.array_equal(
        again.predict_proba(test), tempered.predict_proba(test)
    )
