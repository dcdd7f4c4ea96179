"""Algorithm 1 of the paper: lifelong imitation learning (DAgger with a finite horizon).

    D ← ∅; θ_1 ← θ_0; π̂_1 ← π*
    repeat: run E dialogs with π_i = β_i π* + (1 − β_i) π̂_i under θ_i, the teacher
            labelling every visited belief; D ← last H dialogs of D ∪ D_i;
            θ_{i+1} ← EM(D) (dynamic variant; the static one keeps θ_0);
            π̂_{i+1} ← classifier trained on D.

The loop talks to the world through an `Environment` (a simulated user here; the
service has its own dialogs and calls `retrain` directly), so nothing in it is
simulation-only.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any, Protocol

import numpy as np

from ozmimic.belief import BeliefTracker, DialogModel, Evidence
from ozmimic.learning.dataset import LabeledDialog, Labeler
from ozmimic.learning.retrain import RetrainConfig, RetrainResult, retrain
from ozmimic.policy import ImitationPolicy


class Environment(Protocol):
    """Where the acts are executed: starts a dialog, reports evidence for each act."""

    def reset(self, dialog: int) -> str | None:
        """Start dialog number `dialog` (1-based); returns the user type if known."""
        ...

    def observe(self, act: str) -> Evidence:
        """Execute `act` and return what the robot perceived."""
        ...


def mixture_act(
    teacher_act: str, policy_act: str | None, beta: float, rng: np.random.Generator
) -> tuple[str, bool]:
    """π_i = β π* + (1 − β) π̂: the executed act and whether it was the teacher's."""
    if policy_act is None or rng.random() < beta:
        return teacher_act, True
    return policy_act, False


@dataclass
class DialogRun:
    """A finished dialog and how many of its executed acts were the teacher's."""

    dialog: LabeledDialog
    teacher_turns: int
    user_type: str | None


def run_dialog(
    env: Environment,
    dialog_number: int,
    tracker: BeliefTracker,
    teacher: Labeler,
    policy: ImitationPolicy | None,
    beta: float,
    rng: np.random.Generator,
    end_act: str = "end",
    max_turns: int = 30,
    keep_shown: bool = False,
) -> DialogRun:
    """One dialog under π_i; the teacher labels every visited belief b_{t-1}.

    At `max_turns` the end act is executed (the label stays the teacher's choice). The
    dialog keeps the posteriors it tracked and, with `keep_shown`, the φ each label was
    given on (`LabeledDialog.shown`, for a retraining that pairs each label with it).
    """
    user_type = env.reset(dialog_number)
    state = tracker.initial_state()
    post = tracker.posterior(state)
    posteriors = [post]
    acts: list[str] = []
    evidence: list[Evidence | None] = []
    labels: list[str | None] = []
    teacher_turns = 0
    previous: str | None = None
    for turn in range(1, max_turns + 1):
        label = teacher.decide(post, previous)
        policy_act = None if policy is None else str(policy.predict(post.features)[0])
        act, by_teacher = mixture_act(label, policy_act, beta, rng)
        if turn == max_turns:
            act = end_act
        teacher_turns += int(by_teacher)
        observed = env.observe(act)
        state, post = tracker.update(state, act, observed)
        posteriors.append(post)
        acts.append(act)
        evidence.append(observed)
        labels.append(label)
        previous = act
        if act == end_act:
            break
    # `shown`: the φ each label was given on (Algorithm 1's pairs (b, π*(b)) as visited).
    dialog = LabeledDialog(
        acts=acts,
        evidence=evidence,
        labels=labels,
        user_type=user_type,
        posteriors=posteriors,
        shown=[p.features for p in posteriors[:-1]] if keep_shown else None,
    )
    return DialogRun(dialog=dialog, teacher_turns=teacher_turns, user_type=user_type)


@dataclass(frozen=True)
class BetaSchedule:
    """β_i, the probability of executing the teacher's act in iteration i (1-based).

    - ``"until_full"`` (the paper's suggestion): β_1 until D holds H dialogs, then 0;
    - ``"exponential"``: β_1 · decay^(i−1);
    - ``"constant"``: β_1 always (β = 1: pure teacher demonstrations).
    """

    kind: str = "until_full"
    initial: float = 1.0
    decay: float = 0.5

    def __post_init__(self) -> None:
        if self.kind not in ("until_full", "exponential", "constant"):
            raise ValueError(f"unknown beta schedule {self.kind!r}")
        if not 0.0 <= self.initial <= 1.0:
            raise ValueError("beta must be a probability")

    def value(self, iteration: int, dataset_dialogs: int, horizon: int) -> float:
        if self.kind == "constant":
            return self.initial
        if self.kind == "exponential":
            return self.initial * self.decay ** (iteration - 1)
        return self.initial if dataset_dialogs < horizon else 0.0


@dataclass
class LifelongConfig:
    """Algorithm 1's settings: dialogs, E, H, β schedule, and the retraining."""

    n_dialogs: int = 500
    dialogs_per_iteration: int = 20  # E
    horizon: int = 80  # H
    beta: BetaSchedule = field(default_factory=BetaSchedule)
    retrain: RetrainConfig = field(default_factory=RetrainConfig)
    max_turns: int = 30
    end_act: str = "end"


@dataclass
class Iteration:
    """What happened in one iteration of Algorithm 1."""

    iteration: int
    dialogs_done: int  # dialogs run so far (the last one of this iteration)
    beta: float
    teacher_fraction: float  # share of executed acts that were the teacher's
    dataset_dialogs: int  # |D| after aggregation (≤ H)
    user_types: list[str | None]
    result: RetrainResult


IterationCallback = Callable[[Iteration], None]


def run_lifelong(
    env: Environment,
    teacher: Labeler,
    initial_model: DialogModel,
    initial_policy: ImitationPolicy | None,
    config: LifelongConfig,
    rng: np.random.Generator,
    on_iteration: IterationCallback | None = None,
    on_dialog: Callable[[int, DialogRun], None] | None = None,
) -> list[Iteration]:
    """Run Algorithm 1 for `config.n_dialogs` dialogs, retraining every E dialogs.

    `initial_policy` is π* (None: π̂_1 is the teacher itself). θ_{i+1} is fitted to
    the last H dialogs alone, EM starting from `initial_model` (θ_0); the static
    variant keeps θ_0 throughout.
    """
    E, H = config.dialogs_per_iteration, config.horizon
    dataset: deque[LabeledDialog] = deque(maxlen=H)
    model, policy = initial_model, initial_policy
    tracker = BeliefTracker(model)
    history: list[Iteration] = []
    retrain_config = config.retrain
    done = 0
    iteration = 0
    while done < config.n_dialogs:
        iteration += 1
        beta = config.beta.value(iteration, len(dataset), H)
        batch = min(E, config.n_dialogs - done)
        teacher_turns = total_turns = 0
        types: list[str | None] = []
        for _ in range(batch):
            done += 1
            run = run_dialog(
                env,
                done,
                tracker,
                teacher,
                policy,
                beta,
                rng,
                config.end_act,
                config.max_turns,
                keep_shown=True,
            )
            dataset.append(run.dialog)
            teacher_turns += run.teacher_turns
            total_turns += len(run.dialog)
            types.append(run.user_type)
            if on_dialog is not None:
                on_dialog(done, run)
        # EM starts from θ_0, not θ_i: a probability EM has driven to ~0 (say, off-topic
        # questions while only interested users came) stays ~0 under EM's multiplicative
        # updates, so a warm start cannot adapt when such users arrive.
        result = retrain(list(dataset), initial_model, retrain_config)
        model, policy = result.model, result.policy
        tracker = BeliefTracker(model)
        record = Iteration(
            iteration=iteration,
            dialogs_done=done,
            beta=beta,
            teacher_fraction=teacher_turns / max(total_turns, 1),
            dataset_dialogs=len(dataset),
            user_types=types,
            result=result,
        )
        history.append(record)
        if on_iteration is not None:
            on_iteration(record)
    return history


def summarize(history: list[Iteration]) -> list[dict[str, Any]]:
    """JSON-able digest of a lifelong run (one entry per iteration)."""
    return [
        {
            "iteration": it.iteration,
            "dialogs_done": it.dialogs_done,
            "beta": it.beta,
            "teacher_fraction": it.teacher_fraction,
            "dataset_dialogs": it.dataset_dialogs,
            "metrics": {k: v for k, v in it.result.metrics.items() if k != "cv"},
        }
        for it in history
    ]
