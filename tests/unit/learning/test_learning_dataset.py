"""The teacher dataset reuses the beliefs a dialog was run with, and only under that θ."""

from __future__ import annotations

import pickle
from dataclasses import replace

import numpy as np
import pytest
from tests.fixtures.dialogs import polite_dialogs

from ozmimic.belief import BeliefTracker, DialogModel
from ozmimic.learning.dataset import LabeledDialog, build_dataset, with_posteriors
from ozmimic.learning.retrain import RetrainConfig, learn_model
from ozmimic.policy import get_teacher


@pytest.fixture(scope="module")
def recorded() -> tuple[DialogModel, list[LabeledDialog]]:
    return polite_dialogs(seed=11, n_dialogs=12)


def _forget(dialogs: list[LabeledDialog]) -> list[LabeledDialog]:
    return [replace(d, posteriors=None) for d in dialogs]


def test_a_run_dialog_keeps_the_beliefs_the_filter_would_compute(
    recorded: tuple[DialogModel, list[LabeledDialog]],
) -> None:
    model, dialogs = recorded
    tracker = BeliefTracker(model)
    for dialog in dialogs:
        assert dialog.posteriors is not None
        assert dialog.posteriors[0].model is model
        fresh = tracker.filter(list(dialog.acts), list(dialog.evidence))
        assert len(fresh) == len(dialog.posteriors) == len(dialog) + 1
        for kept, again in zip(dialog.posteriors, fresh, strict=True):
            np.testing.assert_array_equal(kept.features, again.features)


def test_the_same_theta_reuses_the_kept_beliefs_with_the_same_dataset(
    recorded: tuple[DialogModel, list[LabeledDialog]],
) -> None:
    model, dialogs = recorded
    teacher = get_teacher("polite")
    tracker = BeliefTracker(model)
    reused = build_dataset(tracker, dialogs, relabel=teacher)
    filtered = build_dataset(tracker, _forget(dialogs), relabel=teacher)
    np.testing.assert_array_equal(reused.X, filtered.X)
    np.testing.assert_array_equal(reused.y, filtered.y)
    np.testing.assert_array_equal(reused.dialog_index, filtered.dialog_index)
    # The kept beliefs themselves are used: a marked one shows up in the dataset.
    marked = with_posteriors(tracker, _forget(dialogs[:1]))
    assert marked[0].posteriors is not None
    marked[0].posteriors[0].features[0] = 42.0
    assert build_dataset(tracker, marked).X[0, 0] == 42.0
    assert build_dataset(tracker, _forget(marked)).X[0, 0] != 42.0


def test_another_theta_filters_again(recorded: tuple[DialogModel, list[LabeledDialog]]) -> None:
    model, dialogs = recorded
    learned, _ = learn_model(dialogs, model, RetrainConfig(em_max_iter=3))
    teacher = get_teacher("polite")
    under_learned = build_dataset(BeliefTracker(learned), dialogs, relabel=teacher)
    expected = build_dataset(BeliefTracker(learned), _forget(dialogs), relabel=teacher)
    np.testing.assert_array_equal(under_learned.X, expected.X)
    np.testing.assert_array_equal(under_learned.y, expected.y)
    kept = build_dataset(BeliefTracker(model), dialogs, relabel=teacher)
    assert not np.allclose(under_learned.X, kept.X)
    # An equal θ in another object is not taken on trust either: it is filtered again.
    copy = DialogModel.from_dict(model.to_dict(), model.domain)
    np.testing.assert_allclose(
        build_dataset(BeliefTracker(copy), dialogs, relabel=teacher).X, kept.X, atol=1e-12
    )


def test_with_posteriors_attaches_beliefs_under_the_given_theta(
    recorded: tuple[DialogModel, list[LabeledDialog]],
) -> None:
    model, dialogs = recorded
    learned, _ = learn_model(dialogs, model, RetrainConfig(em_max_iter=3))
    tracker = BeliefTracker(learned)
    attached = with_posteriors(tracker, _forget(dialogs))
    assert all(d.posteriors is not None and d.posteriors[0].model is learned for d in attached)
    assert attached == _forget(dialogs)  # the cache takes no part in equality
    np.testing.assert_array_equal(
        build_dataset(tracker, attached).X, build_dataset(tracker, _forget(dialogs)).X
    )


def test_kept_beliefs_are_not_pickled_and_must_fit_the_dialog(
    recorded: tuple[DialogModel, list[LabeledDialog]],
) -> None:
    _, dialogs = recorded
    dialog = dialogs[0]
    assert dialog.posteriors is not None
    restored = pickle.loads(pickle.dumps(dialog))
    assert restored.posteriors is None
    assert restored == dialog
    with pytest.raises(ValueError, match="posteriors"):
        replace(dialog, posteriors=dialog.posteriors[:-1])
