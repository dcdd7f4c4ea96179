"""The filter equals pgmpy's exact inference on every marginal (to 1e-9)."""

from __future__ import annotations

import numpy as np
import pytest
from tests.unit.belief.belief_helpers import random_evidence, reference_likelihood

from ozmimic.belief import BeliefTracker, DialogModel, Evidence
from ozmimic.belief.pgmpy_export import PgmpySliceOracle
from ozmimic.domain import Domain

TOLERANCE = 1e-9


def flat_reference(domain: Domain, tracker: BeliefTracker, evidence: Evidence, act: str):
    ref = reference_likelihood(domain, evidence, act)
    observed = tracker.compiled.layout.observed
    enum = tracker.compiled.observed_enum
    return np.array([ref[tuple(observed[i].states[j] for i, j in enumerate(row))] for row in enum])


def assert_posterior_matches(tracker, post, state, oracle_result) -> None:
    for name, values in oracle_result.items():
        if name == "carried":
            np.testing.assert_allclose(state.joint, values, rtol=0, atol=TOLERANCE)
            continue
        ours = np.array(list(post.marginals[name].values()))
        np.testing.assert_allclose(ours, values, rtol=0, atol=TOLERANCE, err_msg=name)


def test_encoder_likelihood_equals_the_definition(museum, tracker) -> None:
    rng = np.random.default_rng(7)
    for _ in range(300):
        act = museum.system_act_names[rng.integers(9)]
        evidence = random_evidence(rng, museum)
        ours = tracker.encoder.likelihood(evidence, act)
        np.testing.assert_allclose(
            ours, flat_reference(museum, tracker, evidence, act), rtol=0, atol=1e-15
        )


@pytest.mark.slow
def test_random_dialogs_equal_variable_elimination(museum, model, tracker) -> None:
    oracle = PgmpySliceOracle(model, "ve")
    rng = np.random.default_rng(2024)
    compared = 0
    for _dialog in range(25):
        state = tracker.initial_state()
        for _turn in range(int(rng.integers(1, 9))):
            act = museum.system_act_names[rng.integers(9)]
            evidence = random_evidence(rng, museum)
            prior = state.joint
            state, post = tracker.update(state, act, evidence)
            lam = flat_reference(museum, tracker, evidence, act)
            result = oracle.posterior(prior, museum.summary_name_of(act), lam)
            assert_posterior_matches(tracker, post, state, result)
            compared += 1
    assert compared > 80


@pytest.mark.slow
# pgmpy's belief propagation divides messages by the prior's structural zeros (0/0 where a
# state is impossible); what it returns is still compared entry by entry below.
@pytest.mark.filterwarnings("ignore:invalid value encountered in divide:RuntimeWarning")
def test_some_turns_equal_the_junction_tree(museum, model, tracker) -> None:
    oracle = PgmpySliceOracle(model, "bp")
    rng = np.random.default_rng(5)
    state = tracker.initial_state()
    for _ in range(4):
        act = museum.system_act_names[rng.integers(9)]
        evidence = random_evidence(rng, museum)
        prior = state.joint
        state, post = tracker.update(state, act, evidence)
        result = oracle.posterior(prior, museum.summary_name_of(act), state.likelihood)
        assert_posterior_matches(tracker, post, state, result)


def test_a_perturbed_model_still_matches(museum, model) -> None:
    """Not a property of the hand-crafted numbers: random learnable CPDs match too."""
    rng = np.random.default_rng(11)
    updates = {}
    for name in model.learnable:
        shape = model.cpds[name].shape
        updates[name] = rng.dirichlet(np.ones(shape[-1]), size=shape[:-1])
    perturbed = model.with_cpds(updates)
    tracker = BeliefTracker(perturbed)
    oracle = PgmpySliceOracle(perturbed, "ve")
    state = tracker.initial_state()
    for _ in range(12):
        act = museum.system_act_names[rng.integers(9)]
        evidence = random_evidence(rng, museum)
        prior = state.joint
        state, post = tracker.update(state, act, evidence)
        result = oracle.posterior(prior, museum.summary_name_of(act), state.likelihood)
        assert_posterior_matches(tracker, post, state, result)


def test_the_oracle_detects_a_wrong_posterior(museum, model, tracker) -> None:
    """The comparison has teeth: a filter with one CPD changed is caught."""
    changed = model.with_cpds({"o_att": np.array([[0.65, 0.35], [0.2, 0.8]])})
    oracle = PgmpySliceOracle(changed, "ve")
    state, post = tracker.update(tracker.initial_state(), "present", Evidence(attention=True))
    result = oracle.posterior(tracker.initial_state().joint, "present", state.likelihood)
    with pytest.raises(AssertionError):
        assert_posterior_matches(tracker, post, state, result)


def _dialog_model_is_unchanged(model: DialogModel, museum) -> None:
    assert model == DialogModel.from_domain(museum)


def test_model_is_not_mutated_by_tracking(museum, model, tracker) -> None:
    tracker.filter(["present", "offer_more"], [Evidence(user_act="affirm"), None])
    _dialog_model_is_unchanged(model, museum)
