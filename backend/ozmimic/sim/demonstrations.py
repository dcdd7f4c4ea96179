"""Teacher demonstrations (paper, section 4, steps 1–8), with simulated visitors.

1. θ ← hand-crafted; D_T ← ∅.
2. The teacher demonstrates with real (here: simulated) users; record the dialogs.
3. If few were recorded, sample more dialogs *from the model θ*, the teacher choosing
   the acts ("reinforcing the teacher policy").
4. D_T ← D_T ∪ sampled.   5. θ ← EM(D_T).   6. Train the classifier on D_T.
7. Stop when its cross-validated score is good enough, else back to step 3.
8. π* = the classifier, θ_0 = the last θ.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ozmimic.belief import BeliefTracker, DialogModel
from ozmimic.learning.dataset import LabeledDialog, Labeler
from ozmimic.learning.lifelong import run_dialog
from ozmimic.learning.retrain import RetrainConfig, RetrainResult, retrain
from ozmimic.sim.environment import SimulatedEnvironment
from ozmimic.sim.model_sampler import ModelEnvironment
from ozmimic.sim.recognizer import Recognizer
from ozmimic.sim.users import make_user


@dataclass
class DemonstrationConfig:
    """How many dialogs to record and sample, and when the classifier is good enough."""

    user_types: tuple[str, ...] = ("interested", "passive", "chatter")
    dialogs_per_user: int = 7
    sampled_per_round: int = 40
    max_rounds: int = 3
    target_score: float = 0.95  # cross-validated macro-F1 of the classifier (step 7)
    max_turns: int = 30
    retrain: RetrainConfig = field(default_factory=RetrainConfig)


@dataclass
class Demonstrations:
    """The outcome of steps 1–8: π*, θ_0, the teacher dataset, and how it went."""

    recorded: list[LabeledDialog]  # the dialogs with users (the ground-truth set)
    dataset: list[LabeledDialog]  # D_T: recorded + sampled
    model: DialogModel  # θ_0
    result: RetrainResult  # π* = result.policy, with its metrics
    rounds: list[dict[str, Any]]


def record_demonstrations(
    teacher: Labeler,
    model: DialogModel,
    rng: np.random.Generator,
    user_types: Sequence[str],
    dialogs_per_user: int,
    recognizer_mode: str = "nbest",
    max_turns: int = 30,
) -> list[LabeledDialog]:
    """Step 2: the teacher drives `dialogs_per_user` dialogs with each user type."""
    tracker = BeliefTracker(model)
    recognizer = Recognizer(rng, mode=recognizer_mode)
    dialogs: list[LabeledDialog] = []
    number = 0
    for kind in user_types:
        user = make_user(kind, rng)
        env = SimulatedEnvironment(lambda _n, u=user: u, recognizer)  # type: ignore[misc]
        for _ in range(dialogs_per_user):
            number += 1
            run = run_dialog(
                env, number, tracker, teacher, None, 1.0, rng, max_turns=max_turns, keep_shown=True
            )
            dialogs.append(run.dialog)
    return dialogs


def sample_teacher_dialogs(
    teacher: Labeler,
    model: DialogModel,
    rng: np.random.Generator,
    n: int,
    max_turns: int = 30,
    recognizer_mode: str | None = "nbest",
    recognizer_options: Mapping[str, float] | None = None,
) -> list[LabeledDialog]:
    """Step 3: dialogs sampled from θ with the teacher choosing every act.

    With a `recognizer_mode`, sampled user actions are heard through a `Recognizer`
    (as the robot hears real users); None reports the sampled observations (hard).
    `recognizer_options` override that recogniser's error rates (`Recognizer` fields,
    e.g. ``missed_speech``), to visit the states of uncertain hearing more often.
    """
    recognizer = (
        None
        if recognizer_mode is None
        else Recognizer(rng, mode=recognizer_mode, **dict(recognizer_options or {}))
    )
    env = ModelEnvironment(model, rng, recognizer)
    tracker = BeliefTracker(model)
    return [
        run_dialog(
            env, i + 1, tracker, teacher, None, 1.0, rng, max_turns=max_turns, keep_shown=True
        ).dialog
        for i in range(n)
    ]


def demonstrate(
    teacher: Labeler,
    hand_model: DialogModel,
    rng: np.random.Generator,
    config: DemonstrationConfig | None = None,
    recognizer_mode: str = "nbest",
) -> Demonstrations:
    """Steps 1–8 of section 4."""
    config = config or DemonstrationConfig()
    recorded = record_demonstrations(
        teacher,
        hand_model,
        rng,
        config.user_types,
        config.dialogs_per_user,
        recognizer_mode,
        config.max_turns,
    )
    dataset = list(recorded)
    model = hand_model
    rounds: list[dict[str, Any]] = []
    result: RetrainResult | None = None
    for round_number in range(1, config.max_rounds + 1):
        sampled = sample_teacher_dialogs(
            teacher, model, rng, config.sampled_per_round, config.max_turns, recognizer_mode
        )
        dataset.extend(sampled)
        result = retrain(dataset, hand_model, config.retrain)
        model = result.model
        score = result.metrics.get("cross_validated_score")
        rounds.append(
            {
                "round": round_number,
                "dialogs": len(dataset),
                "examples": result.metrics["n_examples"],
                "cross_validated_score": score,
                "estimator": result.metrics["estimator"],
            }
        )
        if score is not None and score >= config.target_score:
            break
    assert result is not None
    return Demonstrations(
        recorded=recorded, dataset=dataset, model=model, result=result, rounds=rounds
    )
