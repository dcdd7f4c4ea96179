"""Nothing in the filter or EM is specific to the museum: a different domain works too.

The kiosk domain has three summary acts, two goals coupled through one user action,
a goal seen only through a cue (`o_yawn`, given as a generic observation) and three
independent chains, so the generic code paths are exercised.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from tests.unit.belief.belief_helpers import lambdas_from_encoder, smoothed_counts

from ozmimic.belief import BeliefTracker, DialogModel, Evidence
from ozmimic.belief.compiled import CompiledSlice
from ozmimic.belief.factored import FactoredBatch, FactoredSlice, factored_expected_counts
from ozmimic.belief.learning import DialogRecord, ParameterLearner, log_likelihood
from ozmimic.belief.pgmpy_export import PgmpySliceOracle
from ozmimic.belief.sampling import sample_dialogs
from ozmimic.domain import Domain, load_domain

KIOSK = Path(__file__).parent / "domains" / "kiosk.toml"


@pytest.fixture(scope="module")
def kiosk() -> Domain:
    return load_domain(KIOSK)


@pytest.fixture(scope="module")
def kiosk_model(kiosk) -> DialogModel:
    return DialogModel.from_domain(kiosk)


def random_kiosk_evidence(rng: np.random.Generator, domain: Domain) -> Evidence:
    users = domain.user_act_names
    roll = rng.random()
    if roll < 0.3:
        first, second = rng.choice(len(users), size=2, replace=False)
        p = float(rng.uniform(0.2, 0.9))
        user_act: str | dict[str, float] | None = {users[first]: p, users[second]: 1 - p}
    elif roll < 0.8:
        user_act = users[rng.integers(len(users))]
    else:
        user_act = None
    yawn = float(rng.random())
    observations = {} if rng.random() < 0.3 else {"o_yawn": {"false": 1 - yawn, "true": yawn}}
    attention = None if rng.random() < 0.3 else float(rng.random())
    return Evidence(user_act=user_act, attention=attention, observations=observations)


def test_structure_is_found_from_the_file(kiosk, kiosk_model) -> None:
    assert kiosk.speech_observations == ("o_req", "o_where")
    factored = FactoredSlice(CompiledSlice(kiosk_model))
    chains = [sorted(v.name for v in chain.hidden) for chain in factored.chains]
    assert sorted(chains) == [
        ["g_help", "g_hurry", "h_req", "u_req"],
        ["g_lost", "u_where"],
        ["g_tired"],
    ]
    tracker = BeliefTracker(kiosk_model)
    assert "o_yawn'=true" in tracker.feature_names and "g_tired=yes" in tracker.feature_names


def test_filter_equals_variable_elimination(kiosk, kiosk_model) -> None:
    tracker = BeliefTracker(kiosk_model)
    oracle = PgmpySliceOracle(kiosk_model, "ve")
    rng = np.random.default_rng(8)
    for _ in range(6):
        state = tracker.initial_state()
        for _ in range(5):
            act = kiosk.system_act_names[rng.integers(len(kiosk.system_act_names))]
            prior = state.joint
            state, post = tracker.update(state, act, random_kiosk_evidence(rng, kiosk))
            result = oracle.posterior(prior, kiosk.summary_name_of(act), state.likelihood)
            np.testing.assert_allclose(state.joint, result["carried"], rtol=0, atol=1e-9)
            for name, values in result.items():
                if name != "carried":
                    ours = list(post.marginals[name].values())
                    np.testing.assert_allclose(ours, values, rtol=0, atol=1e-9, err_msg=name)


def test_expected_counts_equal_smoothed_pgmpy_marginals(kiosk, kiosk_model) -> None:
    rng = np.random.default_rng(4)
    acts = ["ask_need", "inform_route", "greet"]
    evidence = [random_kiosk_evidence(rng, kiosk) for _ in acts]
    factored = FactoredSlice(CompiledSlice(kiosk_model))
    batch = FactoredBatch(factored, [DialogRecord(acts, evidence)])
    _, counts = factored_expected_counts(factored, factored.transitions(kiosk_model), batch)
    tracker = BeliefTracker(kiosk_model)
    expected = smoothed_counts(
        kiosk, kiosk_model, acts, lambdas_from_encoder(tracker, acts, evidence)
    )
    for name in kiosk_model.learnable:
        np.testing.assert_allclose(counts[name], expected[name], rtol=0, atol=1e-9, err_msg=name)


@pytest.mark.slow
def test_em_is_monotone_and_reaches_the_truth(kiosk, kiosk_model) -> None:
    rng = np.random.default_rng(2)
    truth = kiosk_model.with_cpds(
        {
            name: 0.6 * kiosk_model.cpds[name]
            + 0.4
            * rng.dirichlet(
                np.ones(kiosk_model.cpds[name].shape[-1]), size=kiosk_model.cpds[name].shape[:-1]
            )
            for name in kiosk_model.learnable
        }
    )
    data = [s.record for s in sample_dialogs(truth, n_dialogs=40, n_turns=12, seed=5)]
    learner = ParameterLearner(max_iter=150, tol=1e-6).fit(data, kiosk_model)
    history = np.array(learner.log_likelihood_)
    assert np.all(np.diff(history) >= -1e-9 * np.abs(history[1:]))
    assert history[-1] >= log_likelihood(truth, data)
    for name in kiosk_model.clamped:
        assert learner.model_.cpds[name].tobytes() == kiosk_model.cpds[name].tobytes()


def test_batched_counts_are_the_sum_over_dialogs(kiosk, kiosk_model) -> None:
    rng = np.random.default_rng(6)
    dialogs = []
    for length in (4, 1, 7, 4):
        acts = [kiosk.system_act_names[rng.integers(5)] for _ in range(length)]
        dialogs.append(DialogRecord(acts, [random_kiosk_evidence(rng, kiosk) for _ in acts]))
    factored = FactoredSlice(CompiledSlice(kiosk_model))
    transitions = factored.transitions(kiosk_model)
    together = factored_expected_counts(factored, transitions, FactoredBatch(factored, dialogs))
    alone = [
        factored_expected_counts(factored, transitions, FactoredBatch(factored, [d]))
        for d in dialogs
    ]
    assert together[0] == pytest.approx(sum(a[0] for a in alone), rel=1e-12)
    for name in kiosk_model.learnable:
        np.testing.assert_allclose(
            together[1][name], sum(a[1][name] for a in alone), rtol=0, atol=1e-10
        )
