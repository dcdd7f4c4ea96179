"""Scripted wizards for the service-level imitation benchmark (none of them the teachers of
``ozmimic.policy.teachers``: other rules, other orders, other thresholds).

A wizard sees what the console shows: the belief marginals the API returns for the current
turn (``GET /api/v1/dialogs/{id}`` → ``belief``, the marginals of b_{t-1}; its ``a`` is the
act executed last). The *belief* wizards decide from those alone, as the paper asks of a
wizard (section 4, step 2: "decisions solely based on the belief state"), so a classifier
on φ(b) can in principle imitate them exactly. The *watcher* decides from the visitor's
true hidden state (`visitors.TrueState`), as a person watching the visitor would: no
policy on φ(b) can follow it exactly, which is why the bench also estimates a ceiling.

- ``curator``: boredom first; answers on-topic questions, refuses off-topic ones; offers
  more once, then offers questions, then ends.
- ``host``: questions first; answers every question, never offers more, offers questions
  whenever the belief says a question may be coming, and ends when the visitor looks away.
- ``watcher``: answers what the visitor really asked, presents while it really wants more,
  offers questions while it really has one, asks to repeat a mumble.
- ``inconsistent``: ``host``, but on 5% of turns (seeded per dialog) another act, drawn
  uniformly.
"""

from __future__ import annotations

import random
from collections.abc import Mapping
from dataclasses import dataclass

from bench.imitation.visitors import TrueState

Marginals = Mapping[str, Mapping[str, float]]
ACTS = (
    "present",
    "resume_present",
    "offer_more",
    "offer_questions",
    "respond_on-topic",
    "respond_off-topic",
    "refuse_answer",
    "ask_repeat",
    "end",
)
REACTIONS = ("respond_on-topic", "respond_off-topic", "refuse_answer")


@dataclass(frozen=True)
class Choice:
    """The act a wizard chooses, and the act its rules give (they differ only for a wizard
    that is inconsistent on purpose)."""

    act: str
    rule: str


def previous_act(belief: Marginals) -> str | None:
    """The act executed last: the belief's ``a`` marginal (all zero before the first)."""
    acts = belief.get("a") or {}
    if not acts:
        return None
    act, p = max(acts.items(), key=lambda item: item[1])
    return act if p > 0.5 else None


@dataclass(frozen=True)
class View:
    """The marginals the belief wizards read."""

    interest: float  # P(g_more = true)
    curious: float  # P(g_quest = true)
    on: float  # P(u_quest = onTopic)
    off: float  # P(u_quest = offTopic)
    no_question: float  # P(u_quest = noQuestion)
    quiet_quest: float  # P(u_quest = nothingSaid)
    more: float  # P(u_more = more)
    stop: float  # P(u_more = noMore)
    quiet_more: float  # P(u_more = nothingSaid)
    attention: float  # P(o_att = true)

    @classmethod
    def of(cls, b: Marginals) -> View:
        u_quest, u_more = b["u_quest"], b["u_more"]
        return cls(
            interest=b["g_more"]["true"],
            curious=b["g_quest"]["true"],
            on=u_quest["onTopic"],
            off=u_quest["offTopic"],
            no_question=u_quest["noQuestion"],
            quiet_quest=u_quest["nothingSaid"],
            more=u_more["more"],
            stop=u_more["noMore"],
            quiet_more=u_more["nothingSaid"],
            attention=b["o_att"]["true"],
        )


class Wizard:
    """``choose(belief, truth, rng) -> Choice``; ``belief_deciding``: reads only the belief."""

    name = "wizard"
    belief_deciding = True

    def choose(self, belief: Marginals, truth: TrueState, rng: random.Random) -> Choice:
        act = self.rule(belief, truth)
        return Choice(act, act)

    def rule(self, belief: Marginals, truth: TrueState) -> str:
        raise NotImplementedError


class CuratorWizard(Wizard):
    """Boredom first, strict about off-topic questions.

    1. First turn: ``present``.
    2. P(onTopic) ≥ 0.6: ``respond_on-topic``.   3. P(offTopic) ≥ 0.6: ``refuse_answer``.
    4. P(g_more) < 0.3: ``end``.
    5. Something was said (P(nothingSaid) < 0.5 about questions or about more) but no
       reading of it reaches 0.75, and the last act was not ``ask_repeat``: ``ask_repeat``.
    6. P(noMore) ≥ 0.5: ``offer_questions``, or ``end`` right after one.
    7. P(g_more) ≥ 0.65: ``resume_present`` after a reaction to a question, else ``present``.
    8. After ``offer_more``: ``offer_questions``; after ``offer_questions``: ``end``;
       otherwise ``offer_more``.
    """

    name = "curator"
    CLEAR = 0.75

    def rule(self, belief: Marginals, truth: TrueState) -> str:
        prev = previous_act(belief)
        if prev is None:
            return "present"
        b = View.of(belief)
        if b.on >= 0.6:
            return "respond_on-topic"
        if b.off >= 0.6:
            return "refuse_answer"
        if b.interest < 0.3:
            return "end"
        unclear = (b.quiet_quest < 0.5 and max(b.no_question, b.on, b.off) < self.CLEAR) or (
            b.quiet_more < 0.5 and max(b.more, b.stop) < self.CLEAR
        )
        if unclear and prev != "ask_repeat":
            return "ask_repeat"
        if b.stop >= 0.5:
            return "end" if prev == "offer_questions" else "offer_questions"
        if b.interest >= 0.65:
            return "resume_present" if prev in REACTIONS else "present"
        if prev == "offer_more":
            return "offer_questions"
        if prev == "offer_questions":
            return "end"
        return "offer_more"


class HostWizard(Wizard):
    """Questions first, no offers of more; ends when the visitor looks away.

    1. First turn: ``present``.
    2. Something was said about questions (P(nothingSaid) < 0.6) but no reading reaches
       0.7, and the last act was not ``ask_repeat``: ``ask_repeat``.
    3. P(onTopic) ≥ 0.5: ``respond_on-topic``; P(offTopic) ≥ 0.5: ``respond_off-topic``.
    4. P(g_quest) ≥ 0.45, and the last act neither offered questions nor reacted to one:
       ``offer_questions``.
    5. P(o_att = true) < 0.3 and P(g_more) < 0.6: ``end``.
    6. P(g_more) ≥ 0.5: ``resume_present`` after an answer, else ``present``.
    7. After ``offer_questions``: ``end``; otherwise ``offer_questions``.
    """

    name = "host"

    def rule(self, belief: Marginals, truth: TrueState) -> str:
        prev = previous_act(belief)
        if prev is None:
            return "present"
        b = View.of(belief)
        unclear = b.quiet_quest < 0.6 and max(b.no_question, b.on, b.off) < 0.7
        if unclear and prev != "ask_repeat":
            return "ask_repeat"
        if b.on >= 0.5:
            return "respond_on-topic"
        if b.off >= 0.5:
            return "respond_off-topic"
        if b.curious >= 0.45 and prev != "offer_questions" and prev not in REACTIONS:
            return "offer_questions"
        if b.attention < 0.3 and b.interest < 0.6:
            return "end"
        if b.interest >= 0.5:
            return "resume_present" if prev in REACTIONS else "present"
        return "end" if prev == "offer_questions" else "offer_questions"


class WatcherWizard(Wizard):
    """Decides from the visitor's true state, not from the belief.

    1. First turn: ``present``.
    2. The visitor asked a question: answer it (on- or off-topic).
    3. It mumbled something, and the last act was not ``ask_repeat``: ``ask_repeat``.
    4. It said "yes" to "any questions?" and is about to ask: ``offer_questions`` (go on).
    5. It still wants to hear more: ``resume_present`` after an answer, else ``present``.
    6. It still has a question, and questions were not just offered: ``offer_questions``.
    7. ``end``.
    """

    name = "watcher"
    belief_deciding = False

    def rule(self, belief: Marginals, truth: TrueState) -> str:
        prev = previous_act(belief)
        if prev is None:
            return "present"
        said = truth.last_act
        if said == "ask_on-topic":
            return "respond_on-topic"
        if said == "ask_off-topic":
            return "respond_off-topic"
        if said not in (None, "silence") and not truth.clear and prev != "ask_repeat":
            return "ask_repeat"
        if truth.pending_question:
            return "offer_questions"
        if truth.interested:
            return "resume_present" if prev in REACTIONS else "present"
        if truth.wants_question and prev != "offer_questions":
            return "offer_questions"
        return "end"


class InconsistentWizard(HostWizard):
    """``host``, but on ``SLIP`` of the turns another act, drawn uniformly (seeded)."""

    name = "inconsistent"
    SLIP = 0.05

    def choose(self, belief: Marginals, truth: TrueState, rng: random.Random) -> Choice:
        rule = self.rule(belief, truth)
        slip, other = rng.random(), rng.choice([a for a in ACTS if a != rule])
        return Choice(other if slip < self.SLIP else rule, rule)


WIZARDS: dict[str, type[Wizard]] = {
    "curator": CuratorWizard,
    "host": HostWizard,
    "watcher": WatcherWizard,
    "inconsistent": InconsistentWizard,
}


def get_wizard(name: str) -> Wizard:
    if name not in WIZARDS:
        raise ValueError(f"unknown wizard {name!r}; choose from {sorted(WIZARDS)}")
    return WIZARDS[name]()
