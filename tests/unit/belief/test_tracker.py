"""Behaviour of the belief tracker: b_0, φ, serialisation, evidence handling, errors."""

from __future__ import annotations

import json

import numpy as np
import pytest

from ozmimic.belief import (
    BeliefState,
    BeliefTracker,
    DialogModel,
    Evidence,
    ImpossibleEvidenceError,
)


def test_initial_belief_is_the_declared_initial_distribution(museum, model, tracker) -> None:
    post = tracker.posterior(tracker.initial_state())
    assert post.turn == 0 and post.act is None
    assert post.marginals["g_more"] == pytest.approx({"false": 0.2, "true": 0.8})
    assert post.prior_marginals["g_quest"] == pytest.approx({"false": 0.8, "true": 0.2})
    assert post.marginals["h_quest"]["nothingSaid"] == pytest.approx(1.0)
    assert all(p == 0.0 for p in post.marginals["a"].values())
    # P(o_att) before anything is observed is the predictive distribution
    expected_att = 0.2 * 0.3 + 0.8 * 0.8
    assert post.marginals["o_att"]["true"] == pytest.approx(expected_att)


def test_feature_vector_layout(museum, tracker) -> None:
    names = tracker.feature_names
    assert len(names) == tracker.n_features == 9 + 4 + 7 + 4 + 7 + 7 + 9
    assert names[:9] == [f"a={a}" for a in museum.system_act_names]
    assert names[9:11] == ["g_more=false", "g_more=true"]
    assert "h_quest=offTopic" in names and "u_more'=noMore" in names
    assert names[-2:] == ["o_att'=false", "o_att'=true"]
    assert (
        names.index("g_more'=true")
        < names.index("u_more'=more")
        < names.index("h_more'=more")
        < names.index("o_more'=more")
    )
    _, post = tracker.update(tracker.initial_state(), "offer_more", Evidence(user_act="affirm"))
    phi = dict(zip(names, post.features, strict=True))
    assert phi["a=offer_more"] == 1.0 and sum(post.features[:9]) == 1.0
    assert phi["g_more'=true"] == post.marginals["g_more"]["true"]
    assert phi["g_more=true"] == pytest.approx(0.8)  # the prior of this turn
    # every variable's block of φ is a distribution
    for start in range(9, len(names)):
        var = names[start].split("=")[0]
        block = [p for n, p in phi.items() if n.split("=")[0] == var]
        assert sum(block) == pytest.approx(1.0, abs=1e-12)


def test_offer_more_answered_with_yes_raises_interest(tracker) -> None:
    state, before = tracker.initial_state(), tracker.posterior(tracker.initial_state())
    state, yes = tracker.update(state, "offer_more", Evidence(user_act="affirm"))
    _, no = tracker.update(tracker.initial_state(), "offer_more", Evidence(user_act="negate"))
    assert yes.marginals["g_more"]["true"] > before.marginals["g_more"]["true"]
    assert no.marginals["g_more"]["true"] < 0.5
    assert yes.marginals["h_more"]["more"] > 0.9


def test_context_dependent_mapping_of_negate(tracker) -> None:
    s0 = tracker.initial_state()
    _, after_offer_more = tracker.update(s0, "offer_more", Evidence(user_act="negate"))
    _, after_offer_questions = tracker.update(s0, "offer_questions", Evidence(user_act="negate"))
    assert after_offer_more.marginals["o_more"]["noMore"] == pytest.approx(1.0)
    assert after_offer_questions.marginals["o_quest"]["noQuestion"] == pytest.approx(1.0)
    assert after_offer_questions.marginals["o_more"]["nothingSaid"] == pytest.approx(1.0)


def test_missing_evidence_is_pure_prediction(tracker) -> None:
    state, _ = tracker.update(tracker.initial_state(), "offer_more", Evidence(user_act="affirm"))
    nothing, post = tracker.update(state, "present", Evidence())
    _, none = tracker.update(state, "present", None)
    assert np.array_equal(post.features, none.features)
    assert post.log_likelihood == pytest.approx(0.0, abs=1e-12)  # Σ P(o) · 1 = 1
    predicted = state.joint @ tracker.compiled.transition[0]
    np.testing.assert_allclose(nothing.joint, predicted @ tracker.compiled.carry, atol=1e-15)


def test_soft_user_act_couples_the_two_goal_chains(tracker) -> None:
    """Why the exact joint matters: the n-best makes g_more and g_quest dependent."""
    nbest = Evidence(user_act={"request_more": 0.6, "ask_on-topic": 0.4})
    state, _ = tracker.update(tracker.initial_state(), "present", nbest)
    joint = state.joint.reshape(2, 2, 3, 4)
    goals = joint.sum(axis=(2, 3))
    independent = np.outer(goals.sum(axis=1), goals.sum(axis=0))
    assert np.abs(goals - independent).max() > 1e-3
    # and the paper's approximation (prior = product of marginals) answers differently
    marginals = [joint.sum(axis=tuple(j for j in range(4) if j != i)) for i in range(4)]
    product = np.einsum("a,b,c,d->abcd", *marginals).ravel()
    _, exact = tracker.update(state, "offer_more", Evidence(user_act="negate"))
    approx_state = BeliefState(turn=1, joint=product)
    _, approx = tracker.update(approx_state, "offer_more", Evidence(user_act="negate"))
    difference = np.abs(exact.features - approx.features).max()
    assert difference > 1e-3


def test_state_round_trips_through_json(museum, tracker) -> None:
    state = tracker.initial_state()
    for act, ev in [
        ("present", Evidence(attention=0.7)),
        ("offer_more", Evidence(user_act={"affirm": 0.8, "silence": 0.2})),
        ("offer_questions", Evidence(user_act="ask_on-topic", o_more="more")),
    ]:
        state, post = tracker.update(state, act, ev)
    restored = BeliefState.from_dict(json.loads(json.dumps(state.to_dict())))
    assert restored == state and restored.turn == 3
    # another process with its own tracker continues the dialog identically
    other = BeliefTracker(DialogModel.from_domain(museum))
    assert np.array_equal(other.posterior(restored).features, post.features)
    a, pa = tracker.update(state, "respond_on-topic", Evidence(user_act="silence"))
    b, pb = other.update(restored, "respond_on-topic", Evidence(user_act="silence"))
    assert a == b and np.array_equal(pa.features, pb.features)
    assert len(json.dumps(state.to_dict())) < 4000


def test_posterior_of_a_state_is_the_one_update_returned(tracker) -> None:
    state, post = tracker.update(tracker.initial_state(), "present", Evidence(attention=True))
    again = tracker.posterior(state)
    assert np.array_equal(again.features, post.features) and again.act == "present"


def test_explicit_observation_overrides_the_user_act(tracker) -> None:
    s0 = tracker.initial_state()
    _, overridden = tracker.update(
        s0, "offer_more", Evidence(user_act="affirm", o_more={"noMore": 0.9, "more": 0.1})
    )
    _, direct = tracker.update(
        s0, "offer_more", Evidence(o_more={"noMore": 0.9, "more": 0.1}, o_quest="nothingSaid")
    )
    np.testing.assert_allclose(overridden.features, direct.features, atol=1e-14)
    assert overridden.marginals["g_more"]["true"] < 0.5


@pytest.mark.parametrize(
    ("evidence", "field"),
    [
        (Evidence(o_more={"more": 0.5, "noMore": 0.4}), "o_more"),
        (Evidence(o_quest={"onTopic": 0.5, "later": 0.5}), "o_quest"),
        (Evidence(o_quest="maybe"), "o_quest"),
        (Evidence(user_act={"affirm": 0.7, "negate": 0.7}), "user_act"),
        (Evidence(user_act="shout"), "user_act"),
        (Evidence(attention=1.5), "attention"),
        (Evidence(observations={"o_smell": "true"}), "o_smell"),
    ],
)
def test_invalid_evidence_names_the_field(tracker, evidence, field) -> None:
    with pytest.raises(ValueError, match=f"evidence field '{field}'"):
        tracker.update(tracker.initial_state(), "present", evidence)


def test_unknown_act_is_rejected(tracker) -> None:
    with pytest.raises(ValueError, match="unknown system act 'dance'"):
        tracker.update(tracker.initial_state(), "dance", Evidence())


def test_impossible_evidence_is_an_error_not_nan(museum, model) -> None:
    # a perfect recogniser and a user who never says "more" unprompted after `present`
    u_more = model.cpds["u_more"].copy()
    u_more[0] = [[0.9, 0.0, 0.1], [0.99, 0.0, 0.01]]
    strict = model.with_cpds({"o_more": np.eye(3), "u_more": u_more})
    tracker = BeliefTracker(strict)
    with pytest.raises(ImpossibleEvidenceError, match="zero probability") as info:
        tracker.update(tracker.initial_state(), "present", Evidence(o_more="more"))
    assert isinstance(info.value, ValueError) and "'present'" in str(info.value)
    # the same observation after an offer is fine
    _, post = tracker.update(tracker.initial_state(), "offer_more", Evidence(o_more="more"))
    assert np.all(np.isfinite(post.features))


def test_long_dialog_stays_normalised(museum, tracker) -> None:
    rng = np.random.default_rng(3)
    state = tracker.initial_state()
    for _ in range(2000):
        act = museum.system_act_names[rng.integers(9)]
        user = museum.user_act_names[rng.integers(7)]
        state, post = tracker.update(state, act, Evidence(user_act=user, attention=rng.random()))
    assert state.joint.sum() == pytest.approx(1.0, abs=1e-12)
    assert np.all(np.isfinite(post.features)) and state.turn == 2000


def test_a_state_of_another_shape_is_rejected(tracker) -> None:
    with pytest.raises(ValueError, match="carried values"):
        tracker.update(BeliefState(turn=1, joint=np.ones(12) / 12), "present")
