"""Simulated visitors for the service-level imitation benchmark.

A visitor lives for one dialog (one exhibit). ``react(act)`` is what the robot's sensors
report after it executed ``act``, already in the REST wire format of
``POST /api/v1/dialogs/{id}/observations`` (``user_act`` an act or an n-best list
``[{"act", "p"}]``, ``attention`` a probability); ``truth`` is the visitor's hidden state
as a person watching the visitor would see it (for the *watcher* wizard only).

Two populations:

- ``sim``: the paper's user simulator of ``ozmimic.sim`` (a uniform mixture of the
  interested, passive and chatter visitors) heard through its noisy n-best recogniser;
- ``restless``: a visitor written for this benchmark, whose goals change *during* the
  exhibit: interest wears off presentation by presentation at a rate of its own (and
  comes back a little when a question of theirs is answered, drops when refused),
  questions occur to it mid-exhibit, and now and then it loses interest all at once (a
  phone call). Heard through a recogniser of its own: uniform confusions between the
  spoken acts, broader confidences, and one robot in five with a recogniser that reports
  only its top hypothesis.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np

from ozmimic.dialogs.codec import evidence_fields

PRESENT_ACTS = ("present", "resume_present")
ANSWER_ACTS = ("respond_on-topic", "respond_off-topic")
SPOKEN_ACTS = (
    "affirm",
    "negate",
    "request_more",
    "request_stop",
    "ask_on-topic",
    "ask_off-topic",
)
QUESTION_ACTS = ("ask_on-topic", "ask_off-topic")

Observation = dict[str, Any]


@dataclass(frozen=True)
class TrueState:
    """What a person watching the visitor knows after its last reaction."""

    kind: str  # the visitor's type ("interested", "chatter", …, "restless")
    interested: bool  # wants to hear more (g_more)
    wants_question: bool  # still has a question to ask (g_quest)
    pending_question: bool  # said "yes" to "any questions?" and is about to ask
    last_act: str | None  # what it really said last (None before the first act)
    clear: bool  # said it clearly (a mumble is hard to understand for anyone)


class Visitor(Protocol):
    """One visitor for one dialog."""

    @property
    def truth(self) -> TrueState: ...

    def react(self, act: str) -> Observation: ...


def _nbest_wire(distribution: Mapping[str, float]) -> list[dict[str, Any]]:
    """An n-best list as the API takes it: [{act, p}], summing to 1, best first.

    Not rounded: the API accepts lists summing to 1 ± 1e-3, but the server's belief update
    checks the sum to 1e-6 and answers 500 beyond that (seen with 6-digit rounding).
    """
    total = sum(distribution.values())
    items = sorted(
        ((act, p / total) for act, p in distribution.items() if p > 0.0), key=lambda i: -i[1]
    )
    return [{"act": act, "p": p} for act, p in items]


def wire_to_evidence_dict(observation: Observation) -> dict[str, Any]:
    """The wire format back as `ozmimic.belief.Evidence.from_dict` reads it (offline use)."""
    return evidence_fields(observation)


# ---- the paper's simulator (ozmimic.sim) ------------------------------------------------
class SimVisitor:
    """A visitor of ``ozmimic.sim`` (type drawn per dialog) behind its recogniser."""

    def __init__(self, rng: np.random.Generator) -> None:
        from ozmimic.sim.recognizer import Recognizer
        from ozmimic.sim.users import MixtureUser

        self._mixture = MixtureUser(rng)  # draws this dialog's type and resets it
        self._recognizer = Recognizer(rng)
        self._last: str | None = None
        self._clear = True

    @property
    def truth(self) -> TrueState:
        user = self._mixture.current
        return TrueState(
            kind=user.name,
            interested=not user.fulfilled,
            wants_question=user.questions_left > 0,
            pending_question=bool(user.pending_question and user.questions_left > 0),
            last_act=self._last,
            clear=self._clear,
        )

    def react(self, act: str) -> Observation:
        reaction = self._mixture.respond(act)
        self._last, self._clear = reaction.act, reaction.clear
        evidence = self._recognizer.observe(reaction, act)
        observed: Observation = {}
        if isinstance(evidence.user_act, Mapping):
            observed["user_act"] = _nbest_wire(evidence.user_act)
        elif evidence.user_act is not None:
            observed["user_act"] = evidence.user_act
        if evidence.attention is not None:
            observed["attention"] = evidence.attention
        return observed


# ---- the benchmark's own visitor ----------------------------------------------------------
class RestlessVisitor:
    """A visitor whose interest and questions change during the exhibit (see module doc)."""

    kind = "restless"
    P_SUDDEN_LOSS = 0.04  # per presentation: interest gone at once
    P_MUMBLE = 0.12
    WORD_ACCURACY = 0.85  # clear speech; a mumble halves it
    P_MISSED = 0.04  # speech not heard at all
    P_FALSE_ALARM = 0.03  # silence heard as speech

    def __init__(self, rng: np.random.Generator) -> None:
        self.rng = rng
        self.interest = float(rng.uniform(0.6, 1.0))
        self.wear = float(rng.uniform(0.08, 0.25))  # interest lost per presentation
        self.curiosity = float(rng.uniform(0.05, 0.35))  # P(a question occurs) per presentation
        self.p_on_topic = float(rng.uniform(0.3, 0.9))
        self.questions = int(rng.random() < 0.3)
        self.pending = False
        self.top_only = bool(rng.random() < 0.2)  # this robot's recogniser: top hypothesis only
        self._last: str | None = None
        self._said = "silence"
        self._clear = True

    @property
    def interested(self) -> bool:
        return self.interest >= 0.5

    @property
    def truth(self) -> TrueState:
        return TrueState(
            kind=self.kind,
            interested=self.interested,
            wants_question=self.questions > 0,
            pending_question=self.pending and self.questions > 0,
            last_act=self._last,
            clear=self._clear,
        )

    def _chance(self, p: float) -> bool:
        return bool(self.rng.random() < p)

    def _ask(self) -> str:
        self.questions -= 1
        self.pending = False
        return "ask_on-topic" if self._chance(self.p_on_topic) else "ask_off-topic"

    def _goals_move(self, act: str) -> None:
        if act in PRESENT_ACTS:
            self.interest -= self.wear * float(self.rng.uniform(0.5, 1.5))
            if self._chance(self.curiosity):
                self.questions += 1
            if self._chance(self.P_SUDDEN_LOSS):
                self.interest = 0.0
        elif act in ANSWER_ACTS:
            self.interest += 0.1
        elif act == "refuse_answer":
            self.interest -= 0.15
        self.interest = min(max(self.interest, 0.0), 1.0)

    def _act(self, act: str) -> str:
        if act == "end":
            return "silence"
        if act == "ask_repeat":
            return self._said if self._chance(0.75) else "silence"
        if self.pending and self.questions > 0:
            return self._ask()
        if act == "offer_more":
            if self.questions > 0 and self._chance(0.3):
                return self._ask()
            if self.interested:
                if not self._chance(0.9):
                    return "silence"
                return "request_more" if self._chance(0.3) else "affirm"
            if not self._chance(0.85):
                return "silence"
            return "request_stop" if self._chance(0.3) else "negate"
        if act == "offer_questions":
            if self.questions > 0:
                if self._chance(0.75):
                    return self._ask()
                self.pending = True
                return "affirm"
            if not self.interested and self._chance(0.2):
                return "request_stop"
            return "negate" if self._chance(0.7) else "silence"
        # After a presentation, an answer or a refusal: remarks of its own.
        if self.questions > 0 and self._chance(0.5):
            return self._ask()
        if not self.interested and self._chance(0.35):
            return "request_stop"
        if self.interested and self._chance(0.08):
            return "request_more"
        return "silence"

    def _heard(self, said: str, clear: bool) -> dict[str, float]:
        """The recogniser's n-best list over user acts for what was said."""
        rng = self.rng
        if said == "silence":
            if self._chance(self.P_FALSE_ALARM):
                ghost = str(rng.choice(SPOKEN_ACTS))
                confidence = float(rng.uniform(0.4, 0.6))
                return {ghost: confidence, "silence": 1.0 - confidence}
            return {"silence": 1.0}
        if self._chance(self.P_MISSED):
            return {"silence": 0.8, said: 0.2}
        others = [a for a in SPOKEN_ACTS if a != said]
        if self._chance(self.WORD_ACCURACY if clear else self.WORD_ACCURACY / 2):
            top, confidence = said, float(rng.uniform(0.6, 0.97))
            runner_up = str(rng.choice(others))
        else:
            top, confidence = str(rng.choice(others)), float(rng.uniform(0.35, 0.65))
            runner_up = said
        rest = 1.0 - confidence
        share = float(rng.uniform(0.5, 0.9))
        return {top: confidence, runner_up: rest * share, "silence": rest * (1.0 - share)}

    def react(self, act: str) -> Observation:
        self._goals_move(act)
        said = self._act(act)
        clear = said == "silence" or not self._chance(self.P_MUMBLE)
        if said != "silence":
            self._said = said
        self._last, self._clear = said, clear
        heard = self._heard(said, clear)
        attentive = self._chance(0.15 + 0.8 * self.interest)
        cue = float(np.clip(self.rng.normal(0.75 if attentive else 0.3, 0.12), 0.01, 0.99))
        user_act: str | list[dict[str, Any]]
        user_act = max(heard, key=heard.__getitem__) if self.top_only else _nbest_wire(heard)
        return {"user_act": user_act, "attention": round(cue, 4)}


POPULATIONS: dict[str, Callable[[np.random.Generator], Visitor]] = {
    "sim": SimVisitor,
    "restless": RestlessVisitor,
}


def make_visitor(population: str, rng: np.random.Generator) -> Visitor:
    """A new visitor of ``population`` ("sim" or "restless") for one dialog."""
    if population not in POPULATIONS:
        raise ValueError(f"unknown visitor population {population!r}; choose from {POPULATIONS}")
    return POPULATIONS[population](rng)
