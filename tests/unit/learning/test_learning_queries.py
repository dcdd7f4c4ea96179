"""Teacher queries next to its decision boundaries, and folds that keep them with their turn."""

from __future__ import annotations

import numpy as np
import pytest
from tests.fixtures.dialogs import polite_dialogs

from ozmimic.belief import BeliefTracker, DialogModel
from ozmimic.domain import load_domain
from ozmimic.learning.dataset import LabeledDialog, build_dataset
from ozmimic.learning.evaluation import cross_validated_metrics
from ozmimic.learning.queries import BoundaryQueries, FeatureBelief
from ozmimic.learning.retrain import RetrainConfig, retrain
from ozmimic.policy import ImitationPolicy, get_teacher


@pytest.fixture(scope="module")
def recorded() -> tuple[DialogModel, list[LabeledDialog]]:
    return polite_dialogs(seed=5, n_dialogs=30)


def test_each_query_pair_brackets_a_change_of_the_teachers_act(
    recorded: tuple[DialogModel, list[LabeledDialog]],
) -> None:
    model, dialogs = recorded
    tracker = BeliefTracker(model)
    teacher = get_teacher("polite")
    data = build_dataset(tracker, dialogs, relabel=teacher)
    asker = BoundaryQueries(teacher, tuple(tracker.feature_names), other_previous_acts=False)
    rows = asker.query(data.X)
    names = tracker.feature_names
    assert len(rows) > 0 and len(rows) % 2 == 0
    moved_blocks = set()
    for k in range(0, len(rows), 2):
        near, far, source = rows.X[k], rows.X[k + 1], data.X[rows.origin[k]]
        assert rows.origin[k] == rows.origin[k + 1]
        previous = data_previous_act(source, names)
        # the labels are the teacher's, on either side of a change of its act
        assert rows.y[k] == teacher.decide(FeatureBelief(near, names), previous)
        assert rows.y[k + 1] == teacher.decide(FeatureBelief(far, names), previous)
        assert rows.y[k] != rows.y[k + 1]
        assert rows.y[k] == data.y[rows.origin[k]]
        # one block moved, still a distribution, the pair close together
        changed = {names[i].split("=")[0] for i in np.flatnonzero(~np.isclose(far, source))}
        assert len(changed) == 1
        moved_blocks |= changed
        block = [i for i, n in enumerate(names) if n.split("=")[0] in changed]
        assert np.isclose(far[block].sum(), 1.0) and far[block].min() >= 0
        assert np.abs(far - near).max() <= asker.step / 2**asker.bisections + 1e-12
    assert moved_blocks <= set(asker.blocks)
    # first turns (no previous act: the teacher always presents) are never queried
    first = np.flatnonzero(
        data.X[:, : len(load_domain("museum").system_act_names)].sum(axis=1) == 0
    )
    assert first.size and not set(first) & set(rows.origin)


def test_the_teacher_is_asked_about_the_same_belief_after_other_previous_acts(
    recorded: tuple[DialogModel, list[LabeledDialog]],
) -> None:
    model, dialogs = recorded
    tracker = BeliefTracker(model)
    names = tracker.feature_names
    teacher = get_teacher("polite")
    data = build_dataset(tracker, dialogs, relabel=teacher)
    both = BoundaryQueries(teacher, tuple(names)).query(data.X)
    moved = BoundaryQueries(teacher, tuple(names), other_previous_acts=False).query(data.X)
    acts = [i for i, n in enumerate(names) if n.startswith("a=")]
    swapped = [
        k
        for k in range(len(both))
        if not np.array_equal(both.X[k][acts], data.X[both.origin[k]][acts])
    ]
    assert len(swapped) == len(both) - len(moved) > 0
    labels_after: dict[str, set[str]] = {}
    for k in swapped:
        x, source = both.X[k], data.X[both.origin[k]]
        previous = data_previous_act(x, names)
        assert previous is not None and x[acts].sum() == 1.0
        # only the previous act differs, and the teacher's act with it
        assert np.array_equal(np.delete(x, acts), np.delete(source, acts))
        assert both.y[k] == teacher.decide(FeatureBelief(x, names), previous)
        assert both.y[k] != data.y[both.origin[k]]
        labels_after.setdefault(previous, set()).add(str(both.y[k]))
    # the polite teacher's rules that hinge on the previous act show up
    assert "resume_present" in labels_after["respond_on-topic"]
    assert "ask_repeat" not in labels_after.get("ask_repeat", set())
    # after "any questions?" the wrap-up ends: no more offers, no second offer of questions
    assert "end" in labels_after["offer_questions"]
    assert not {"offer_more", "offer_questions"} & labels_after["offer_questions"]


def data_previous_act(x: np.ndarray, names: list[str]) -> str | None:
    acts = [(i, n.split("=", 1)[1]) for i, n in enumerate(names) if n.startswith("a=")]
    values = [x[i] for i, _ in acts]
    return None if sum(values) == 0 else acts[int(np.argmax(values))][1]


@pytest.mark.slow
def test_a_row_tied_to_its_origin_never_trains_the_fold_that_scores_it() -> None:
    # Labels are noise, so a fold can only score well by having seen the scored row.
    rng = np.random.default_rng(0)
    X = rng.random((300, 6))
    y = rng.choice(["a", "b"], size=300)
    groups = np.arange(300) // 3
    copies = (X.copy(), y.copy())
    tied = cross_validated_metrics(
        ImitationPolicy(estimator="random_forest").fit(X, y),
        X,
        y,
        extra=copies,
        groups=groups,
        extra_origin=np.arange(300),
    )
    leaked = cross_validated_metrics(
        ImitationPolicy(estimator="random_forest").fit(X, y),
        X,
        y,
        extra=copies,
        groups=groups,
    )
    assert tied is not None and leaked is not None
    assert tied["accuracy"] < 0.62
    assert leaked["accuracy"] > 0.95
    # the same rule in the policy's own model selection
    both = np.vstack([X, X])
    labels = np.concatenate([y, y])
    flags = np.r_[np.zeros(300, dtype=bool), np.ones(300, dtype=bool)]
    honest = ImitationPolicy(estimator="random_forest").fit(
        both, labels, train_only=flags, origin=np.r_[np.full(300, -1), np.arange(300)]
    )
    seen = ImitationPolicy(estimator="random_forest").fit(both, labels, train_only=flags)
    assert honest.cv_scores_["random_forest"] < 0.62
    assert seen.cv_scores_["random_forest"] > 0.95
    with pytest.raises(ValueError, match="only train_only rows"):
        ImitationPolicy().fit(X, y, origin=np.zeros(300))


def test_retrain_adds_the_queries_and_needs_a_scripted_teacher(
    recorded: tuple[DialogModel, list[LabeledDialog]],
) -> None:
    model, dialogs = recorded
    teacher = get_teacher("polite")
    config = RetrainConfig(learn_model=False, relabel=teacher, teacher_queries=True)
    result = retrain(dialogs, model, config)
    assert result.queries is not None and result.dataset is not None
    assert result.metrics["n_teacher_queries"] == len(result.queries) > 0
    assert result.queries.origin.min() >= 0
    assert result.queries.origin.max() < len(result.dataset)
    with pytest.raises(ValueError, match="scripted teacher"):
        retrain(dialogs, model, RetrainConfig(learn_model=False, teacher_queries=True))
