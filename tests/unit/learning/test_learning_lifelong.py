"""Algorithm 1: the horizon, the retraining schedule, β, static vs dynamic θ."""

from __future__ import annotations

import numpy as np
import pytest

from ozmimic.belief import BeliefTracker, DialogModel
from ozmimic.domain import load_domain
from ozmimic.learning.lifelong import (
    BetaSchedule,
    DialogRun,
    Iteration,
    LifelongConfig,
    mixture_act,
    run_dialog,
    run_lifelong,
)
from ozmimic.learning.retrain import RetrainConfig
from ozmimic.policy import ImitationPolicy, get_teacher
from ozmimic.sim.environment import SimulatedEnvironment
from ozmimic.sim.experiment import model_parameters
from ozmimic.sim.recognizer import Recognizer
from ozmimic.sim.users import make_user


@pytest.fixture(scope="module")
def hand_model() -> DialogModel:
    return DialogModel.from_domain(load_domain("museum"))


def environment(
    seed: int, kind: str = "mixture"
) -> tuple[SimulatedEnvironment, np.random.Generator]:
    rng = np.random.default_rng(seed)
    user = make_user(kind, rng)
    return SimulatedEnvironment(lambda _n: user, Recognizer(rng)), rng


def lifelong(
    model: DialogModel,
    beta: BetaSchedule,
    learn: bool,
    n: int = 50,
    seed: int = 0,
    initial_policy: ImitationPolicy | None = None,
    kind: str = "mixture",
) -> tuple[list[Iteration], list[DialogRun]]:
    env, rng = environment(seed, kind)
    teacher = get_teacher("polite")
    config = LifelongConfig(
        n_dialogs=n,
        dialogs_per_iteration=10,
        horizon=20,
        beta=beta,
        retrain=RetrainConfig(learn_model=learn, em_max_iter=5, relabel=teacher),
    )
    runs: list[DialogRun] = []
    history = run_lifelong(
        env, teacher, model, initial_policy, config, rng, on_dialog=lambda _n, run: runs.append(run)
    )
    return history, runs


def always(act: str, n_features: int) -> ImitationPolicy:
    """A policy that answers `act` whatever the belief (a single-act dataset)."""
    return ImitationPolicy(estimator="linear_svm").fit(np.zeros((2, n_features)), [act, act])


@pytest.mark.slow
def test_retrains_every_E_and_keeps_at_most_H(hand_model: DialogModel) -> None:
    history, _ = lifelong(hand_model, BetaSchedule("until_full"), learn=True, n=55)
    assert [it.dialogs_done for it in history] == [10, 20, 30, 40, 50, 55]
    assert [it.dataset_dialogs for it in history] == [10, 20, 20, 20, 20, 20]
    assert all(it.result.metrics["n_dialogs"] <= 20 for it in history)


def test_beta_one_executes_only_teacher_acts(hand_model: DialogModel) -> None:
    # π̂_1 disagrees with the teacher on nearly every turn: with β = 1 it never acts.
    wrong = always("refuse_answer", BeliefTracker(hand_model).n_features)
    history, runs = lifelong(
        hand_model, BetaSchedule("constant", 1.0), learn=False, n=30, initial_policy=wrong
    )
    for it in history:
        assert it.teacher_fraction == 1.0
    labels = [label for run in runs for label in run.dialog.labels]
    assert labels.count("refuse_answer") < 0.05 * len(labels)  # the policy would differ
    for run in runs:
        dialog = run.dialog
        executed = dialog.acts[:-1] if len(dialog) == 30 else dialog.acts
        assert executed == dialog.labels[: len(executed)]
        assert run.teacher_turns == len(dialog)


def test_beta_zero_executes_the_policys_acts(hand_model: DialogModel) -> None:
    # The counterpart: with β = 0 the same policy acts (and the teacher only labels).
    wrong = always("refuse_answer", BeliefTracker(hand_model).n_features)
    history, runs = lifelong(
        hand_model, BetaSchedule("constant", 0.0), learn=False, n=10, initial_policy=wrong
    )
    assert history[0].teacher_fraction == 0.0
    for run in runs:
        dialog = run.dialog
        assert dialog.acts[0] == "refuse_answer" and run.teacher_turns == 0
        assert dialog.labels[0] == "present"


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


@pytest.mark.slow
def test_after_the_horizon_fills_the_learned_policy_acts(hand_model: DialogModel) -> None:
    history, _ = lifelong(hand_model, BetaSchedule("until_full"), learn=False, n=50)
    assert [it.beta for it in history] == [1.0, 1.0, 0.0, 0.0, 0.0]
    assert history[0].teacher_fraction == 1.0
    assert history[-1].teacher_fraction == 0.0


@pytest.mark.slow
def test_a_dialog_keeps_the_belief_each_label_was_given_on(hand_model: DialogModel) -> None:
    _, runs = lifelong(hand_model, BetaSchedule("constant", 1.0), learn=False, n=10)
    for run in runs:
        dialog = run.dialog
        assert dialog.shown is not None and dialog.posteriors is not None
        for t, phi in enumerate(dialog.shown):
            assert phi is not None
            assert np.array_equal(phi, dialog.posteriors[t].features)
            assert (
                get_teacher("polite").decide(dialog.posteriors[t], dialog.posteriors[t].act)
                == (dialog.labels[t])
            )


def parameter(model: DialogModel, label: str) -> float:
    return model_parameters(model)[label]


INTEREST = "P(g_more'=true | present, g_more=true)"
QUESTIONS = "P(g_quest'=true | present, g_quest=false)"
OFF_TOPIC = "P(u_quest=offTopic | offer_questions, g_quest=true)"


def test_static_keeps_theta(hand_model: DialogModel) -> None:
    static, _ = lifelong(hand_model, BetaSchedule("until_full"), learn=False, n=20, kind="passive")
    assert all(it.result.model is hand_model for it in static)


@pytest.mark.slow
def test_dynamic_learns_the_users_behaviour(hand_model: DialogModel) -> None:
    # Passive visitors lose interest fast and ask nothing: EM on their dialogs lowers the
    # interest and question rates well below the hand-crafted values; chatters raise the
    # off-topic share of questions.
    passive, _ = lifelong(hand_model, BetaSchedule("until_full"), learn=True, n=20, kind="passive")
    learned = passive[-1].result.model
    assert parameter(learned, INTEREST) < parameter(hand_model, INTEREST) - 0.2
    assert parameter(learned, QUESTIONS) < parameter(hand_model, QUESTIONS) / 2
    chatter, _ = lifelong(hand_model, BetaSchedule("until_full"), learn=True, n=20, kind="chatter")
    assert parameter(chatter[-1].result.model, OFF_TOPIC) > parameter(hand_model, OFF_TOPIC) + 0.15
    # Only the learnable CPDs move; the clamped history and observation models do not.
    assert set(learned.learnable) == {"g_more", "g_quest", "u_more", "u_quest"}
    for name in hand_model.clamped:
        assert np.array_equal(learned.cpds[name], hand_model.cpds[name])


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
