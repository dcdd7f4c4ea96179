"""Algorithm 1: the horizon, the retraining schedule, β, static vs dynamic θ."""

from __future__ import annotations

import numpy as np
import pytest

from ozmimic.belief import BeliefTracker, DialogModel
from ozmimic.domain import load_domain
from ozmimic.learning.lifelong import (
    BetaSchedule,
    Iteration,
    LifelongConfig,
    mixture_act,
    run_dialog,
    run_lifelong,
)
from ozmimic.learning.retrain import RetrainConfig
from ozmimic.policy import ImitationPolicy, get_teacher
from ozmimic.sim.environment import SimulatedEnvironment
from ozmimic.sim.recognizer import Recognizer
from ozmimic.sim.users import make_user


@pytest.fixture(scope="module")
def hand_model() -> DialogModel:
    return DialogModel.from_domain(load_domain("museum"))


def environment(seed: int) -> tuple[SimulatedEnvironment, np.random.Generator]:
    rng = np.random.default_rng(seed)
    user = make_user("mixture", rng)
    return SimulatedEnvironment(lambda _n: user, Recognizer(rng)), rng


def lifelong(
    model: DialogModel, beta: BetaSchedule, learn: bool, n: int = 50, seed: int = 0
) -> tuple[list[Iteration], list[tuple[int, int]]]:
    env, rng = environment(seed)
    teacher = get_teacher("polite")
    config = LifelongConfig(
        n_dialogs=n,
        dialogs_per_iteration=10,
        horizon=20,
        beta=beta,
        retrain=RetrainConfig(learn_model=learn, em_max_iter=5, relabel=teacher),
    )
    lengths: list[tuple[int, int]] = []
    history = run_lifelong(
        env,
        teacher,
        model,
        None,
        config,
        rng,
        on_dialog=lambda n, run: lengths.append((n, run.teacher_turns - len(run.dialog))),
    )
    return history, lengths


def test_retrains_every_E_and_keeps_at_most_H(hand_model: DialogModel) -> None:
    history, _ = lifelong(hand_model, BetaSchedule("until_full"), learn=True, n=55)
    assert [it.dialogs_done for it in history] == [10, 20, 30, 40, 50, 55]
    assert [it.dataset_dialogs for it in history] == [10, 20, 20, 20, 20, 20]
    assert all(it.result.metrics["n_dialogs"] <= 20 for it in history)


def test_beta_one_executes_only_teacher_acts(hand_model: DialogModel) -> None:
    history, lengths = lifelong(hand_model, BetaSchedule("constant", 1.0), learn=False, n=30)
    for it in history:
        assert it.teacher_fraction == 1.0
    assert all(diff == 0 for _, diff in lengths)


def test_beta_one_dialogs_follow_the_labels(hand_model: DialogModel) -> None:
    env, rng = environment(3)
    tracker = BeliefTracker(hand_model)
    teacher = get_teacher("strict")
    X = np.random.default_rng(0).random((30, tracker.n_features))
    bad_policy = ImitationPolicy(estimator="decision_tree").fit(X, ["end", "present"] * 15)
    for n in range(20):
        run = run_dialog(env, n, tracker, teacher, bad_policy, 1.0, rng)
        executed = run.dialog.acts[:-1] if len(run.dialog) == 30 else run.dialog.acts
        assert executed == run.dialog.labels[: len(executed)]


def test_after_the_horizon_fills_the_learned_policy_acts(hand_model: DialogModel) -> None:
    history, _ = lifelong(hand_model, BetaSchedule("until_full"), learn=False, n=50)
    assert [it.beta for it in history] == [1.0, 1.0, 0.0, 0.0, 0.0]
    assert history[0].teacher_fraction == 1.0
    assert history[-1].teacher_fraction == 0.0


def test_static_keeps_theta_and_dynamic_learns_it(hand_model: DialogModel) -> None:
    static, _ = lifelong(hand_model, BetaSchedule("until_full"), learn=False, n=20)
    dynamic, _ = lifelong(hand_model, BetaSchedule("until_full"), learn=True, n=20)
    assert all(it.result.model == hand_model for it in static)
    assert dynamic[-1].result.model != hand_model
    assert set(dynamic[-1].result.model.learnable) == {"g_more", "g_quest", "u_more", "u_quest"}
    for name in hand_model.clamped:
        assert np.array_equal(dynamic[-1].result.model.cpds[name], hand_model.cpds[name])


def test_mixture_act_follows_beta() -> None:
    rng = np.random.default_rng(0)
    picks = [mixture_act("present", "end", 0.3, rng)[1] for _ in range(4000)]
    assert abs(np.mean(picks) - 0.3) < 0.03
    assert mixture_act("present", None, 0.0, rng) == ("present", True)


def test_beta_schedules() -> None:
    assert BetaSchedule("until_full").value(3, 79, 80) == 1.0
    assert BetaSchedule("until_full").value(5, 80, 80) == 0.0
    assert BetaSchedule("exponential", 1.0, 0.5).value(3, 0, 80) == 0.25
    with pytest.raises(ValueError):
        BetaSchedule("sometimes")
