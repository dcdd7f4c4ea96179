"""EM over whole dialogs: monotone, maximum likelihood, exact counts, clamped models fixed."""

from __future__ import annotations

import logging

import numpy as np
import pytest
from tests.unit.belief.belief_helpers import reference_likelihood, smoothed_counts

from ozmimic.belief import BeliefTracker, DialogModel, Evidence, ImpossibleEvidenceError
from ozmimic.belief.learning import DialogRecord, ParameterLearner, log_likelihood
from ozmimic.belief.sampling import sample_dialogs

logging.getLogger("pgmpy").setLevel(logging.ERROR)


def true_model(model: DialogModel, seed: int, mix: float = 0.5) -> DialogModel:
    """Known parameters away from the hand-crafted ones (where EM starts)."""
    rng = np.random.default_rng(seed)
    return model.with_cpds(
        {
            name: (1 - mix) * model.cpds[name]
            + mix
            * rng.dirichlet(np.ones(model.cpds[name].shape[-1]), size=model.cpds[name].shape[:-1])
            for name in model.learnable
        }
    )


def records(sampled) -> list[DialogRecord]:
    return [s.record for s in sampled]


def with_soft_evidence(sampled, seed: int) -> list[DialogRecord]:
    """Blur half of the observations into distributions (keeps the data likelihood finite)."""
    rng = np.random.default_rng(seed)
    result = []
    for s in sampled:
        evidence = []
        for ev in s.record.evidence:
            if rng.random() < 0.5:
                p = float(rng.uniform(0.5, 0.95))
                other = {"more": "noMore", "noMore": "nothingSaid", "nothingSaid": "more"}
                evidence.append(
                    Evidence(
                        o_more={ev.o_more: p, other[ev.o_more]: 1 - p},
                        o_quest=ev.o_quest,
                        attention=p,
                    )
                )
            else:
                evidence.append(ev)
        result.append(DialogRecord(s.record.acts, evidence))
    return result


def restless_visitors(model: DialogModel) -> DialogModel:
    """A user population unlike the hand-crafted one: bored sooner, more questions,
    vaguer answers to offers (the kind of change lifelong learning must follow)."""
    present, offer_more = 0, 1
    g_more, g_quest, u_more = (model.cpds[n].copy() for n in ("g_more", "g_quest", "u_more"))
    g_more[present] = [[0.95, 0.05], [0.25, 0.75]]
    g_quest[present] = [[0.70, 0.30], [0.05, 0.95]]
    u_more[offer_more] = [[0.30, 0.10, 0.60], [0.25, 0.70, 0.05]]
    return model.with_cpds({"g_more": g_more, "g_quest": g_quest, "u_more": u_more})


@pytest.fixture(scope="module")
def truth(model) -> DialogModel:
    return restless_visitors(model)


@pytest.fixture(scope="module")
def training(truth):
    return sample_dialogs(truth, n_dialogs=80, n_turns=20, seed=11)


@pytest.fixture(scope="module")
def fitted(training, model) -> ParameterLearner:
    return ParameterLearner(max_iter=300, tol=1e-8).fit(records(training), model)


@pytest.mark.parametrize("accelerate", [True, False])
def test_log_likelihood_never_decreases(training, model, accelerate) -> None:
    data = with_soft_evidence(training[:40], seed=2)
    learner = ParameterLearner(max_iter=40, tol=0, accelerate=accelerate).fit(data, model)
    history = np.array(learner.log_likelihood_)
    assert len(history) > 20
    assert np.all(np.diff(history) >= -1e-9 * np.abs(history[1:]))
    assert history[-1] > history[0] + 10  # it did learn something


def test_reaches_the_likelihood_of_the_true_parameters(fitted, training, truth, model) -> None:
    data = records(training)
    assert fitted.converged_
    assert fitted.log_likelihood_[-1] >= log_likelihood(truth, data)
    assert fitted.log_likelihood_[-1] == pytest.approx(
        log_likelihood(fitted.model_, data), rel=1e-12
    )
    assert log_likelihood(model, data) < log_likelihood(truth, data)  # start was worse


def goal_accuracy(model: DialogModel, held_out) -> dict[str, float]:
    """Share of turns where the more probable value of each goal is the true one."""
    tracker = BeliefTracker(model)
    hits = {"g_more": 0, "g_quest": 0}
    total = 0
    for s in held_out:
        posteriors = tracker.filter(list(s.record.acts), list(s.record.evidence))
        for post, hidden in zip(posteriors[1:], s.hidden, strict=True):
            total += 1
            for goal in hits:
                guess = max(post.marginals[goal], key=post.marginals[goal].get)
                hits[goal] += guess == hidden[goal]
    return {goal: n / total for goal, n in hits.items()}


@pytest.mark.slow
def test_learned_model_tracks_goals_about_as_well_as_the_truth(fitted, truth, model) -> None:
    held_out = sample_dialogs(truth, n_dialogs=60, n_turns=20, seed=99)
    learned, true = goal_accuracy(fitted.model_, held_out), goal_accuracy(truth, held_out)
    hand_crafted = goal_accuracy(model, held_out)
    for goal in ("g_more", "g_quest"):
        assert learned[goal] >= true[goal] - 0.03, (goal, learned, true)
        assert true[goal] > 0.7  # the goals are trackable, so the comparison means something
    assert learned["g_more"] > hand_crafted["g_more"]  # learning the new users helped


@pytest.mark.slow
def test_random_truth_the_interest_goal_is_still_tracked(model) -> None:
    # Dirichlet-perturbed parameters leave g_quest barely identifiable; g_more, seen
    # through attention and offers, must still be tracked as well as by the truth.
    truth = true_model(model, seed=1, mix=0.3)
    data = records(sample_dialogs(truth, n_dialogs=80, n_turns=20, seed=11))
    learner = ParameterLearner(max_iter=150, tol=1e-6).fit(data, model)
    assert learner.log_likelihood_[-1] >= log_likelihood(truth, data)
    held_out = sample_dialogs(truth, n_dialogs=60, n_turns=20, seed=99)
    learned, true = goal_accuracy(learner.model_, held_out), goal_accuracy(truth, held_out)
    assert learned["g_more"] >= true["g_more"] - 0.02


@pytest.mark.slow
def test_well_observed_rows_converge_to_the_truth(truth, model) -> None:
    # What the offers reveal, P(u_more | a=offer_more, g_more), and the boredom rate
    # P(g_more | a=present, g_more) are well observed; rows such as P(u_quest | ...,
    # g_quest=true) are seen through few, noisy question turns and converge far slower.
    present, offer_more = 0, 1
    errors = []
    for n in (10, 60, 300):
        data = records(sample_dialogs(truth, n_dialogs=n, n_turns=20, seed=1000 + n))
        learned = ParameterLearner(max_iter=200, tol=1e-7).fit(data, model).model_
        errors.append(
            max(
                np.abs(learned.cpds["u_more"][offer_more] - truth.cpds["u_more"][offer_more]).max(),
                np.abs(learned.cpds["g_more"][present] - truth.cpds["g_more"][present]).max(),
            )
        )
    assert errors[2] < errors[1] < errors[0], errors
    assert errors[2] < 0.07, errors


def test_clamped_cpds_stay_bit_identical(fitted, model) -> None:
    for name in model.clamped:
        assert fitted.model_.cpds[name].tobytes() == model.cpds[name].tobytes()
    assert fitted.model_.initial.keys() == model.initial.keys()
    assert any(not np.array_equal(fitted.model_.cpds[n], model.cpds[n]) for n in model.learnable)


def test_unvisited_rows_keep_their_prior(truth, model) -> None:
    never_end = [a for a in model.domain.system_act_names if a != "end"]
    sampled = sample_dialogs(
        truth, 30, 15, seed=4, choose_act=lambda rng, t, prev: never_end[rng.integers(8)]
    )
    learned = ParameterLearner(max_iter=50).fit(records(sampled), model).model_
    end = 5
    for name in model.learnable:
        np.testing.assert_allclose(
            learned.cpds[name][end], model.cpds[name][end], rtol=0, atol=1e-12
        )


def test_fit_is_deterministic(training, model) -> None:
    data = records(training[:20])
    a = ParameterLearner(max_iter=30).fit(data, model)
    b = ParameterLearner(max_iter=30).fit(data, model)
    assert a.log_likelihood_ == b.log_likelihood_ and a.model_ == b.model_


def test_log_likelihood_equals_the_filters(training, model) -> None:
    data = with_soft_evidence(training[:5], seed=3)
    tracker = BeliefTracker(model)
    total = sum(
        post.log_likelihood for d in data for post in tracker.filter(list(d.acts), list(d.evidence))
    )
    assert log_likelihood(model, data) == pytest.approx(total, rel=1e-12)


def test_dialogs_of_different_lengths(training, model) -> None:
    # padding must not change anything: the batch equals the sum of single dialogs
    data = [
        DialogRecord(d.acts[:k], d.evidence[:k])
        for d, k in zip(records(training[:4]), (3, 20, 0, 7), strict=True)
    ]
    together = log_likelihood(model, data)
    alone = sum(log_likelihood(model, [d]) for d in data)
    assert together == pytest.approx(alone, rel=1e-12)


def test_impossible_evidence_in_training_data(museum, model) -> None:
    u_more = model.cpds["u_more"].copy()
    u_more[0] = [[0.9, 0.0, 0.1], [0.99, 0.0, 0.01]]
    strict = model.with_cpds({"o_more": np.eye(3), "u_more": u_more})
    data = [DialogRecord(["offer_more", "present"], [Evidence(o_more="more")] * 2)]
    with pytest.raises(ImpossibleEvidenceError, match="dialog 0, turn 2"):
        ParameterLearner().fit(data, strict)


def test_expected_counts_equal_smoothed_pgmpy_marginals(museum, model) -> None:
    """One E-step on a 3-turn dialog equals Σ_t P(family_t | all evidence) from pgmpy."""
    from ozmimic.belief.compiled import CompiledSlice
    from ozmimic.belief.factored import FactoredBatch, FactoredSlice, factored_expected_counts

    acts = ["present", "offer_more", "present"]
    evidence = [
        Evidence(user_act={"request_more": 0.6, "ask_on-topic": 0.4}, attention=0.7),
        Evidence(user_act="negate"),
        Evidence(attention=False),
    ]
    factored = FactoredSlice(CompiledSlice(model))
    assert len(factored.chains) == 2  # the interest chain and the question chain
    batch = FactoredBatch(factored, [DialogRecord(acts, evidence)])
    _, counts = factored_expected_counts(factored, factored.transitions(model), batch)

    lambdas = [
        reference_likelihood(museum, ev, act) for act, ev in zip(acts, evidence, strict=True)
    ]
    smoothed = smoothed_counts(museum, model, acts, lambdas)
    for name in model.learnable:
        expected = smoothed[name]
        np.testing.assert_allclose(counts[name], expected, rtol=0, atol=1e-9, err_msg=name)


# --- the anchored (MAP) prior ---------------------------------------------------------------
def anchored(strength: float, **kwargs) -> ParameterLearner:
    return ParameterLearner(prior="anchored", prior_strength=strength, **kwargs)


def test_anchored_prior_keeps_unvisited_rows_at_the_anchor(truth, model) -> None:
    # EM starts from `truth` but the prior is centred on the hand-crafted `model`: rows the
    # data never visit (a = end) end at the anchor exactly, not at the starting point.
    never_end = [a for a in model.domain.system_act_names if a != "end"]
    sampled = sample_dialogs(
        truth, 30, 15, seed=4, choose_act=lambda rng, t, prev: never_end[rng.integers(8)]
    )
    learned = anchored(10.0, max_iter=50).fit(records(sampled), truth, anchor=model).model_
    end = 5
    for name in model.learnable:
        np.testing.assert_allclose(
            learned.cpds[name][end], model.cpds[name][end], rtol=0, atol=1e-12
        )
    for name in model.clamped:  # the anchor's clamped CPDs play no part
        assert learned.cpds[name].tobytes() == truth.cpds[name].tobytes()


@pytest.mark.parametrize("accelerate", [True, False])
def test_anchored_objective_never_decreases(training, model, accelerate) -> None:
    data = with_soft_evidence(training[:40], seed=2)
    learner = anchored(10.0, max_iter=40, tol=0, accelerate=accelerate).fit(data, model)
    objective = np.array(learner.objective_)
    assert len(objective) == len(learner.log_likelihood_) > 20
    assert np.all(np.diff(objective) >= -1e-9 * np.abs(objective[1:]))
    # the log-prior is ≤ 0, so the objective lies below the log-likelihood
    assert np.all(objective <= np.array(learner.log_likelihood_) + 1e-9)


def test_anchored_prior_of_strength_zero_is_maximum_likelihood(training, model) -> None:
    data = records(training[:20])
    ml = ParameterLearner(max_iter=30, prior_strength=0.0).fit(data, model)
    map_ = anchored(0.0, max_iter=30).fit(data, model)
    assert map_.model_ == ml.model_
    assert map_.log_likelihood_ == ml.log_likelihood_ == map_.objective_


def test_anchored_prior_shrinks_toward_the_anchor(training, truth, model) -> None:
    # Stronger priors give estimates nearer the anchor; far more visits than pseudo-counts
    # (the offers' answers, P(u_more | offer_more, ·)) still move toward the data.
    data = records(training)
    offer_more = 1

    def distance(learned: DialogModel, reference: DialogModel) -> float:
        return max(
            float(np.abs(learned.cpds[n] - reference.cpds[n]).max()) for n in model.learnable
        )

    fits = {s: anchored(s, max_iter=200, tol=1e-8).fit(data, model).model_ for s in (1, 30, 1e6)}
    assert distance(fits[1e6], model) < 1e-3
    assert distance(fits[30], model) < distance(fits[1], model)
    hand_row = model.cpds["u_more"][offer_more]
    true_row = truth.cpds["u_more"][offer_more]
    for strength in (1, 30):  # the data still move a well-visited row toward the truth
        learned_row = fits[strength].cpds["u_more"][offer_more]
        assert np.abs(learned_row - true_row).max() < np.abs(hand_row - true_row).max()


def test_anchored_fit_is_deterministic(training, model) -> None:
    data = records(training[:20])
    a = anchored(10.0, max_iter=30).fit(data, model, anchor=model)
    b = anchored(10.0, max_iter=30).fit(data, model)
    assert a.objective_ == b.objective_ and a.model_ == b.model_


def test_prior_is_checked(training, model) -> None:
    with pytest.raises(ValueError, match="prior must be one of"):
        ParameterLearner(prior="flat").fit(records(training[:2]), model)
