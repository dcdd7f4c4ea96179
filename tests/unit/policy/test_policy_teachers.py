"""The scripted teachers follow their documented rules on hand-made beliefs."""

from __future__ import annotations

from dataclasses import dataclass

import pytest

from ozmimic.policy import get_teacher

QUEST_STATES = ("nothingSaid", "noQuestion", "onTopic", "offTopic")


@dataclass
class Belief:
    """A hand-made belief: only the marginals the teachers read."""

    marginals: dict[str, dict[str, float]]


def belief(
    interest: float = 0.9,
    quest: tuple[float, float, float, float] = (1.0, 0.0, 0.0, 0.0),
    more: tuple[float, float, float] = (1.0, 0.0, 0.0),
) -> Belief:
    """quest = P(u_quest = nothingSaid, noQuestion, onTopic, offTopic); more likewise."""
    return Belief(
        {
            "g_more": {"false": 1 - interest, "true": interest},
            "u_quest": dict(zip(QUEST_STATES, quest, strict=True)),
            "u_more": dict(zip(("nothingSaid", "more", "noMore"), more, strict=True)),
            "h_quest": {"nothingSaid": 1.0, "noQuestion": 0.0, "onTopic": 0.0, "offTopic": 0.0},
        }
    )


ON_TOPIC = (0.1, 0.0, 0.85, 0.05)
OFF_TOPIC = (0.1, 0.0, 0.05, 0.85)
UNCLEAR_QUESTION = (0.2, 0.1, 0.4, 0.3)
UNCLEAR_MORE = (0.3, 0.35, 0.35)


@pytest.mark.parametrize("name", ["polite", "strict", "guessing"])
def test_every_teacher_starts_by_presenting(name: str) -> None:
    assert get_teacher(name).decide(belief(interest=0.1), None) == "present"


@pytest.mark.parametrize(
    ("b", "previous", "expected"),
    [
        (belief(0.9), "present", "present"),
        (belief(0.9), "respond_on-topic", "resume_present"),
        (belief(0.9), "refuse_answer", "resume_present"),
        (belief(0.5), "present", "offer_more"),
        (belief(0.5), "offer_more", "offer_questions"),
        (belief(0.2), "present", "offer_questions"),
        (belief(0.2), "offer_questions", "end"),
        # the wrap-up ends: no offer of more in reply to "any questions?" answered no
        (belief(0.5), "offer_questions", "end"),
        (belief(0.5, quest=(0.05, 0.95, 0.0, 0.0)), "offer_questions", "end"),
        (belief(0.9), "offer_questions", "present"),
        (belief(0.5), "ask_repeat", "offer_more"),
        (belief(0.2, quest=ON_TOPIC), "present", "respond_on-topic"),
        (belief(0.2, quest=OFF_TOPIC), "offer_questions", "respond_off-topic"),
        (belief(0.9, quest=UNCLEAR_QUESTION), "offer_questions", "ask_repeat"),
        (belief(0.5, more=UNCLEAR_MORE), "offer_more", "ask_repeat"),
        # never ask to repeat twice in a row: the unclear utterance is let go
        (belief(0.9, quest=UNCLEAR_QUESTION), "ask_repeat", "present"),
    ],
)
def test_polite_rules(b: Belief, previous: str, expected: str) -> None:
    assert get_teacher("polite").decide(b, previous) == expected


@pytest.mark.parametrize(
    ("b", "previous", "expected"),
    [
        (belief(0.9, quest=OFF_TOPIC), "offer_questions", "refuse_answer"),
        (belief(0.9, quest=ON_TOPIC), "offer_questions", "respond_on-topic"),
        (belief(0.9, quest=ON_TOPIC), "ask_repeat", "respond_on-topic"),
        # asked without permission
        (belief(0.9, quest=ON_TOPIC), "present", "refuse_answer"),
        (belief(0.9, quest=UNCLEAR_QUESTION), "present", "refuse_answer"),
        (belief(0.9, quest=UNCLEAR_QUESTION), "offer_questions", "ask_repeat"),
        (belief(0.5), "present", "offer_more"),
        (belief(0.5), "offer_questions", "end"),
        (belief(0.9), "refuse_answer", "resume_present"),
    ],
)
def test_strict_rules(b: Belief, previous: str, expected: str) -> None:
    assert get_teacher("strict").decide(b, previous) == expected


@pytest.mark.parametrize(
    ("b", "previous", "expected"),
    [
        (belief(0.55), "present", "present"),
        (belief(0.45), "present", "offer_questions"),
        (belief(0.45), "offer_questions", "end"),
        (belief(0.9, quest=OFF_TOPIC), "present", "respond_off-topic"),
        (belief(0.9), "respond_off-topic", "resume_present"),
    ],
)
def test_guessing_rules(b: Belief, previous: str, expected: str) -> None:
    assert get_teacher("guessing").decide(b, previous) == expected


def test_guessing_never_offers_more() -> None:
    teacher = get_teacher("guessing")
    for interest in [i / 20 for i in range(21)]:
        for previous in ("present", "offer_more", "respond_on-topic", "ask_repeat"):
            assert teacher.decide(belief(interest), previous) != "offer_more"


@pytest.mark.parametrize("name", ["polite", "strict"])
@pytest.mark.parametrize("interest", [0.36, 0.5, 0.69])
def test_a_visitor_who_keeps_saying_no_is_not_offered_more_and_questions_in_turn(
    name: str, interest: float
) -> None:
    # Middling interest that the "no"s do not move: offer more once, offer questions
    # once, end (the reported loop was offer_more, offer_questions, offer_more, …).
    teacher = get_teacher(name)
    no_question = belief(interest, quest=(0.05, 0.95, 0.0, 0.0))
    acts: list[str] = [teacher.decide(belief(interest), "present")]
    while acts[-1] != "end" and len(acts) < 10:
        heard = no_question if acts[-1] == "offer_questions" else belief(interest)
        acts.append(teacher.decide(heard, acts[-1]))
    assert acts == ["offer_more", "offer_questions", "end"]


def test_teachers_only_see_the_summary_of_the_previous_act() -> None:
    # present and resume_present share a summary act; the decision cannot differ.
    for name in ("polite", "strict", "guessing"):
        teacher = get_teacher(name)
        for interest in (0.2, 0.5, 0.9):
            b = belief(interest)
            assert teacher.decide(b, "present") == teacher.decide(b, "resume_present")


def test_unknown_teacher_is_refused() -> None:
    with pytest.raises(ValueError, match="unknown teacher"):
        get_teacher("rude")


def test_fast_belief_view_equals_the_marginals_view() -> None:
    from ozmimic.belief import BeliefTracker, DialogModel, Evidence
    from ozmimic.domain import load_domain
    from ozmimic.policy.teachers import BeliefView

    tracker = BeliefTracker(DialogModel.from_domain(load_domain("museum")))
    state = tracker.initial_state()
    posts = [tracker.posterior(state)]
    for act, heard in [
        ("present", {"ask_on-topic": 0.4, "ask_off-topic": 0.35, "negate": 0.25}),
        ("offer_more", "affirm"),
        ("offer_questions", {"negate": 0.9, "silence": 0.1}),
    ]:
        state, post = tracker.update(state, act, Evidence(user_act=heard, attention=0.3))
        posts.append(post)
    for post in posts:
        assert BeliefView.of_posterior(post) == BeliefView.of(post.marginals)
