"""The recogniser reports noisy evidence, not the user's true act."""

from __future__ import annotations

import numpy as np

from ozmimic.belief import BeliefTracker, DialogModel, Evidence
from ozmimic.domain import load_domain
from ozmimic.sim.recognizer import Recognizer
from ozmimic.sim.users import UserReaction


def top(evidence: Evidence) -> str:
    act = evidence.user_act
    assert act is not None
    return act if isinstance(act, str) else max(act, key=lambda k: act[k])


def test_hard_mode_errs_at_about_the_configured_rate() -> None:
    rec = Recognizer(np.random.default_rng(0), mode="hard")
    heard = [rec.observe(UserReaction("affirm", True), "offer_more") for _ in range(4000)]
    right = np.mean([h.user_act == "affirm" for h in heard])
    expected = (1 - rec.missed_speech) * rec.word_accuracy
    assert abs(right - expected) < 0.03
    assert all(isinstance(h.user_act, str) and isinstance(h.attention, bool) for h in heard)
    attention_right = np.mean([h.attention is True for h in heard])
    assert abs(attention_right - rec.attention_accuracy) < 0.03


def test_nbest_lists_are_distributions_and_wrong_tops_are_less_confident() -> None:
    rec = Recognizer(np.random.default_rng(1), mode="nbest")
    right, wrong = [], []
    for _ in range(3000):
        ev = rec.observe(UserReaction("ask_on-topic", False), "offer_questions")
        assert isinstance(ev.user_act, dict)
        assert abs(sum(ev.user_act.values()) - 1.0) < 1e-9
        assert isinstance(ev.attention, float) and 0.0 <= ev.attention <= 1.0
        best = top(ev)
        if best == "silence":
            continue
        (right if best == "ask_on-topic" else wrong).append(ev.user_act[best])
    assert len(wrong) > 100
    assert np.mean(right) > np.mean(wrong) + 0.2


def test_evidence_is_accepted_by_the_filter() -> None:
    domain = load_domain("museum")
    tracker = BeliefTracker(DialogModel.from_domain(domain))
    rec = Recognizer(np.random.default_rng(2))
    state = tracker.initial_state()
    for user_act in domain.user_act_names:
        for system_act in ("offer_more", "offer_questions", "present"):
            state, post = tracker.update(
                state, system_act, rec.observe(UserReaction(user_act, True), system_act)
            )
            assert abs(sum(post.marginals["u_quest"].values()) - 1.0) < 1e-9


def test_same_seed_same_evidence() -> None:
    a = Recognizer(np.random.default_rng(7))
    b = Recognizer(np.random.default_rng(7))
    reaction = UserReaction("negate", True)
    assert [a.observe(reaction, "offer_more") for _ in range(50)] == [
        b.observe(reaction, "offer_more") for _ in range(50)
    ]
