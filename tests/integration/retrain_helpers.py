"""Recorded dialogs for retrain tests: the paper's simulated visitors and a scripted teacher,
written into the database as the turn loop stores them (acts, observations, labels)."""

from __future__ import annotations

from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from datetime import UTC, datetime, timedelta
from typing import Any

import numpy as np
from tests.fixtures.app import make_settings

from ozmimic.app import build_runtime
from ozmimic.app.runtime import Runtime
from ozmimic.belief import BeliefTracker, DialogModel
from ozmimic.db import make_engine, make_sessionmaker
from ozmimic.domain import load_domain
from ozmimic.learning.dataset import LabeledDialog
from ozmimic.orm import Dialog, Turn
from ozmimic.policy import get_teacher
from ozmimic.registry.service import ensure_handcrafted_model
from ozmimic.sim.demonstrations import record_demonstrations

USER_TYPES = ("interested", "passive", "chatter")


def simulated_dialogs(n: int, seed: int = 0, teacher: str = "polite") -> list[LabeledDialog]:
    """`n` teacher demonstrations with the three user types in turn (fixed seed)."""
    model = DialogModel.from_domain(load_domain("museum"))
    per_user = -(-n // len(USER_TYPES))
    dialogs = record_demonstrations(
        get_teacher(teacher), model, np.random.default_rng(seed), USER_TYPES, per_user
    )
    # Interleave the user types so that any window holds all three.
    ordered = [dialogs[k * per_user + i] for i in range(per_user) for k in range(len(USER_TYPES))]
    return ordered[:n]


def observation_json(evidence: Any) -> dict[str, Any]:
    """The observation as POST …/observations stores it (n-best lists as [{act, p}])."""
    data: dict[str, Any] = evidence.to_dict()
    data.pop("observations", None)
    if isinstance(data.get("user_act"), dict):
        data["user_act"] = [{"act": a, "p": p} for a, p in data["user_act"].items()]
    return data


Relabel = Callable[[int, int, str | None], str | None]


@contextmanager
def seeded_runtime(database_url: str, **settings: Any) -> Iterator[Runtime]:
    """A runtime on the database with its hand-crafted version stored (retrains in a thread)."""
    runtime = build_runtime(make_settings(database_url, retrain_executor="thread", **settings))
    with runtime.sessionmaker.begin() as session:
        ensure_handcrafted_model(session, runtime.domain)
    try:
        yield runtime
    finally:
        runtime.engine.dispose()


def record_dialogs(
    database_url: str,
    dialogs: Sequence[LabeledDialog],
    robot: str = "robot-1",
    relabel: Relabel | None = None,
    excluded: bool = False,
    meta: dict[str, Any] | None = None,
    features: bool = True,
) -> list[int]:
    """Insert ended dialogs; ``relabel(dialog_id, turn, label)`` may change stored labels.

    Each turn stores the φ(b_{t-1}) the wizard saw under the hand-crafted θ, as the turn
    loop does (``features=False``: none, as in an imported dialog)."""
    domain = load_domain("museum")
    tracker = BeliefTracker(DialogModel.from_domain(domain))
    state = tracker.initial_state()
    marginals = {
        v: {k: float(p) for k, p in d.items()}
        for v, d in tracker.posterior(state).marginals.items()
    }
    engine = make_engine(database_url)
    ids: list[int] = []
    try:
        with make_sessionmaker(engine).begin() as session:
            start = datetime.now(UTC)
            for index, recorded in enumerate(dialogs):
                ended = start + timedelta(milliseconds=index)
                dialog = Dialog(
                    robot=robot,
                    mode="wizard",
                    beta=1.0,
                    meta=dict(meta or {}),
                    status="ended",
                    current_turn=len(recorded),
                    belief=state.to_dict(),
                    marginals=marginals,
                    seed=index,
                    model_version_id=1,
                    created_by="tests",
                    ended_at=ended,
                    end_reason="end_act",
                )
                session.add(dialog)
                session.flush()
                shown = tracker.filter(list(recorded.acts), list(recorded.evidence))
                for t, (act, evidence, label) in enumerate(
                    zip(recorded.acts, recorded.evidence, recorded.labels, strict=True), start=1
                ):
                    stored = relabel(dialog.id, t, label) if relabel else label
                    session.add(
                        Turn(
                            dialog_id=dialog.id,
                            turn=t,
                            model_version_id=1,
                            teacher_turn=True,
                            act=act,
                            summary_act=domain.summary_of(act),
                            source="wizard",
                            decided_by="tests",
                            label=stored,
                            label_by="tests" if stored else None,
                            excluded=excluded,
                            observation=observation_json(evidence),
                            features=(
                                [float(x) for x in shown[t - 1].features] if features else None
                            ),
                            observed_at=ended,
                        )
                    )
                ids.append(dialog.id)
    finally:
        engine.dispose()
    return ids
