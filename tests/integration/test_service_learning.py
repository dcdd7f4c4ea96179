"""What the service learns from: labels with the φ their wizard saw, every reported turn in
order (the empty one too), teaching dialogs for the classifier only, one configuration."""

from __future__ import annotations

from collections.abc import Iterator

import numpy as np
import pytest
from sqlalchemy import select, update
from tests.integration.retrain_helpers import record_dialogs, seeded_runtime, simulated_dialogs

from ozmimic.app.runtime import Runtime
from ozmimic.belief import BeliefTracker, DialogModel, Evidence
from ozmimic.learning.config import SERVICE_LEARNING
from ozmimic.learning.dataset import build_dataset
from ozmimic.orm import Dialog, ModelVersion, Turn
from ozmimic.policy import ImitationPolicy
from ozmimic.retraining import RetrainJob, RetrainRunner
from ozmimic.retraining.repository import RetrainRepository
from ozmimic.retraining.window import build_window

HOLDOUT_EVERY = 4


@pytest.fixture
def runtime(database_url: str) -> Iterator[Runtime]:
    with seeded_runtime(
        database_url, retrain_horizon=60, retrain_holdout_every=HOLDOUT_EVERY
    ) as runtime:
        yield runtime


def window_of(runtime: Runtime) -> object:
    with runtime.read_sessionmaker() as session:
        repository = RetrainRepository(session)
        dialogs = repository.window(100)
        return build_window(dialogs, repository.observed_turns([d.id for d in dialogs]))


def newest_version(runtime: Runtime) -> ModelVersion:
    with runtime.read_sessionmaker() as session:
        version = session.scalars(select(ModelVersion).order_by(ModelVersion.id.desc())).first()
        assert version is not None
        return version


def test_a_turn_with_an_empty_observation_stays_in_its_place(runtime: Runtime) -> None:
    """{"turn": t} (nothing heard, nothing seen) is a turn: EM and the classifier see the
    acts after it where they were, and its label still counts."""
    [dialog_id] = record_dialogs(runtime.settings.database_url, simulated_dialogs(1, seed=4))
    with runtime.sessionmaker.begin() as session:
        session.execute(
            update(Turn).where(Turn.dialog_id == dialog_id, Turn.turn == 2).values(observation={})
        )
        stored = list(
            session.scalars(select(Turn).where(Turn.dialog_id == dialog_id).order_by(Turn.turn))
        )
        acts, labels = [t.act for t in stored], [t.label for t in stored]
    window = window_of(runtime)
    [labeled] = window.dialogs  # type: ignore[attr-defined]
    assert labeled.acts == acts and labeled.labels == labels
    assert labeled.evidence[1] == Evidence() and labeled.evidence[1].is_empty
    assert not labeled.evidence[0].is_empty


def test_labels_train_with_the_features_their_wizard_saw(runtime: Runtime) -> None:
    """A retrain keeps each label with the φ stored on its turn, whatever θ EM finds."""
    ids = record_dialogs(runtime.settings.database_url, simulated_dialogs(24, seed=5))
    window = window_of(runtime)
    with runtime.read_sessionmaker() as session:
        stored = {
            (t.dialog_id, t.turn): t.features
            for t in session.scalars(select(Turn).where(Turn.dialog_id.in_(ids)))
        }
    first = window.dialogs[0]  # type: ignore[attr-defined]
    assert [list(phi) for phi in first.shown] == [
        stored[(ids[0], t)] for t in range(1, len(first) + 1)
    ]
    # Under another θ the rebuilt beliefs differ; the shown pairing does not move.
    domain = runtime.domain
    hand = DialogModel.from_domain(domain)
    rng = np.random.default_rng(0)
    # Another θ: every learnable CPD row moved towards a random distribution.
    other = hand.with_cpds(
        {
            name: 0.5 * hand.cpds[name]
            + 0.5 * rng.dirichlet(np.ones(hand.cpds[name].shape[-1]), hand.cpds[name].shape[:-1])
            for name in hand.learnable
        }
    )
    tracker = BeliefTracker(other)
    shown = build_dataset(tracker, window.dialogs, pairing="shown")  # type: ignore[attr-defined]
    rebuilt = build_dataset(tracker, window.dialogs, pairing="rebuilt")  # type: ignore[attr-defined]
    assert np.array_equal(shown.y, rebuilt.y)
    assert not np.allclose(shown.X, rebuilt.X)
    first_labeled = next(t for t, label in enumerate(first.labels) if label is not None)
    assert np.array_equal(shown.X[0], np.asarray(stored[(ids[0], first_labeled + 1)]))

    outcome = RetrainRunner(runtime.settings, runtime.engine, domain).run(RetrainJob("test"))
    assert outcome.version_id is not None, outcome.reason
    version = newest_version(runtime)
    assert version.metrics["pairing"] == "shown" and version.metrics["grouped_folds"]


def test_the_service_retrains_with_the_one_learning_configuration(runtime: Runtime) -> None:
    record_dialogs(runtime.settings.database_url, simulated_dialogs(24, seed=6))
    outcome = RetrainRunner(runtime.settings, runtime.engine, runtime.domain).run(
        RetrainJob("test")
    )
    assert outcome.version_id is not None, outcome.reason
    version = newest_version(runtime)
    policy = ImitationPolicy.from_dict(version.policy or {})
    assert policy.candidates == SERVICE_LEARNING.candidates
    assert policy.cv == SERVICE_LEARNING.cv and policy.calibrate == SERVICE_LEARNING.calibrate
    assert set(version.metrics["cv_scores"]) == set(SERVICE_LEARNING.candidates)
    assert (policy.derived is not None) == SERVICE_LEARNING.derived_features
    calibration = version.metrics["held_out_calibration"]
    assert 0.0 <= calibration["ece"] <= 1.0
    assert sum(b["turns"] for b in calibration["bins"]) == calibration["turns"] > 0


def test_teaching_dialogs_train_the_classifier_only(runtime: Runtime) -> None:
    """Dialogs whose visitor was sampled from θ are never held out and never fed to EM."""
    url = runtime.settings.database_url
    people = record_dialogs(url, simulated_dialogs(16, seed=7))
    taught = record_dialogs(
        url,
        simulated_dialogs(8, seed=8),
        meta={"demo": True, "user_type": "model", "teaching": True},
    )
    window = window_of(runtime)
    assert window.teaching == [False] * len(people) + [True] * len(taught)  # type: ignore[attr-defined]
    assert window.people().dialog_ids == people  # type: ignore[attr-defined]
    train, held = window.split(HOLDOUT_EVERY)  # type: ignore[attr-defined]
    assert set(taught) <= set(train.dialog_ids) and not set(taught) & set(held.dialog_ids)
    assert held.dialog_ids == [i for i in people if i % HOLDOUT_EVERY == 0]

    outcome = RetrainRunner(runtime.settings, runtime.engine, runtime.domain).run(
        RetrainJob("test")
    )
    assert outcome.version_id is not None, outcome.reason
    metrics = newest_version(runtime).metrics
    assert metrics["n_teaching_dialogs"] == len(taught)
    assert set(taught) <= set(metrics["train_dialog_ids"])
    assert not set(taught) & set(metrics["held_out_dialog_ids"])
    with runtime.read_sessionmaker() as session:
        flagged = session.scalars(select(Dialog.id).where(Dialog.id.in_(taught))).all()
    assert sorted(flagged) == taught
