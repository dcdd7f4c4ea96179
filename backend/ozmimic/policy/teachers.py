"""Scripted teachers (paper, section 5): *polite*, *strict* and *guessing* wizards.

A teacher decides **from the belief alone**, as the paper requires of a wizard: the
posterior marginals of b_{t-1} and the previous system act. The previous act enters only
through its *summary* act (the DBN node `a`, part of φ), so every rule is a function of
φ and a classifier on φ can, in principle, imitate it exactly.

The rules are ordered; the first that applies decides. Quantities read from the belief
(all posterior marginals of the current slice):

- ``interest``  = P(g_more = true)
- ``on, off, no_question, quiet_quest`` = P(u_quest = onTopic | offTopic | noQuestion |
  nothingSaid)  (what the user's last act said about questions)
- ``more, stop, quiet_more`` = P(u_more = more | noMore | nothingSaid)

Every condition is a threshold on *one* of these marginals or a test of the previous
act, i.e. an axis-aligned boundary in φ: a consistent wizard, as the paper asks for,
whose decisions a classifier can reproduce.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Protocol

import numpy as np
from numpy.typing import NDArray

from ozmimic.domain import Domain, load_domain

Marginals = Mapping[str, Mapping[str, float]]


class HasMarginals(Protocol):
    """Anything with posterior marginals (a `ozmimic.belief.Posterior`, or a test belief)."""

    @property
    def marginals(self) -> Marginals: ...


@dataclass(frozen=True)
class BeliefView:
    """The few belief quantities the teachers' rules read."""

    interest: float
    on: float
    off: float
    no_question: float
    quiet_quest: float
    more: float
    stop: float
    quiet_more: float

    @classmethod
    def of(cls, marginals: Marginals) -> BeliefView:
        u_quest, u_more = marginals["u_quest"], marginals["u_more"]
        return cls(
            interest=marginals["g_more"]["true"],
            on=u_quest["onTopic"],
            off=u_quest["offTopic"],
            no_question=u_quest["noQuestion"],
            quiet_quest=u_quest["nothingSaid"],
            more=u_more["more"],
            stop=u_more["noMore"],
            quiet_more=u_more["nothingSaid"],
        )

    @classmethod
    def of_posterior(cls, posterior: HasMarginals) -> BeliefView:
        """From a `Posterior`'s feature vector when it has one (no dict building: the
        teachers run on every turn of every simulated dialog), else from its marginals."""
        names = getattr(posterior, "feature_names", None)
        features = getattr(posterior, "features", None)
        if names is None or features is None:
            return cls.of(posterior.marginals)
        index = view_columns(names)
        if isinstance(features, np.ndarray):
            return cls(*features[index].tolist())
        return cls(*(float(features[i]) for i in index))

    def question_unclear(self, sure: float, clear: float) -> bool:
        """Something was probably said about questions (P(nothingSaid) < `sure`), but no
        reading of it is clear (each < `clear`)."""
        return self.quiet_quest < sure and max(self.no_question, self.on, self.off) < clear

    def more_unclear(self, sure: float, clear: float) -> bool:
        """Something was probably said about hearing more, but no reading is clear."""
        return self.quiet_more < sure and max(self.more, self.stop) < clear


# The φ entries behind each BeliefView field, in field order (tracker feature names).
_VIEW_FEATURES = (
    "g_more'=true",
    "u_quest'=onTopic",
    "u_quest'=offTopic",
    "u_quest'=noQuestion",
    "u_quest'=nothingSaid",
    "u_more'=more",
    "u_more'=noMore",
    "u_more'=nothingSaid",
)
_FEATURE_INDEX: dict[int, tuple[object, NDArray[np.intp]]] = {}


def view_columns(feature_names: Sequence[str]) -> NDArray[np.intp]:
    """The columns of φ behind each `BeliefView` field (cached per names object)."""
    index = _FEATURE_INDEX.get(id(feature_names))
    if index is None or index[0] is not feature_names:
        position = {n: i for i, n in enumerate(feature_names)}
        index = (feature_names, np.asarray([position[f] for f in _VIEW_FEATURES], dtype=np.intp))
        _FEATURE_INDEX[id(feature_names)] = index
    return index[1]


class Teacher:
    """Base of the scripted teachers: `decide(posterior, previous_act) -> act`.

    Thresholds (class attributes): a belief >= ``SURE`` (0.5) counts as heard; an
    utterance is *clear* when one reading reaches ``CLEAR`` (0.8); interest >=
    ``INTERESTED`` counts as sure interest and < ``BORED`` as sure boredom.
    """

    name = "teacher"
    SURE = 0.5
    CLEAR = 0.8
    INTERESTED = 0.7
    BORED = 0.35

    def __init__(self, domain: Domain | None = None) -> None:
        self.domain = domain if domain is not None else load_domain("museum")
        self._summary = {a: self.domain.summary_name_of(a) for a in self.domain.system_act_names}

    def previous_summary(self, previous_act: str | None) -> str | None:
        """The summary act (state of node `a`) of the previous act; None at the start."""
        return None if previous_act is None else self._summary[previous_act]

    def decide(self, posterior: HasMarginals, previous_act: str | None) -> str:
        """The act this teacher wants next, given b_{t-1} and the previous act."""
        return self.rule(BeliefView.of_posterior(posterior), self.previous_summary(previous_act))

    def decide_features(
        self,
        X: NDArray[np.float64],
        feature_names: Sequence[str],
        previous_acts: Sequence[str | None],
    ) -> list[str]:
        """`decide` for many beliefs given as rows of φ, one previous act per row (the
        same rules; no posterior objects, for asking the teacher about many beliefs)."""
        views = np.asarray(X, dtype=np.float64)[:, view_columns(feature_names)].tolist()
        summary = self.previous_summary
        return [
            self.rule(BeliefView(*v), summary(p)) for v, p in zip(views, previous_acts, strict=True)
        ]

    def rule(self, b: BeliefView, prev: str | None) -> str:
        raise NotImplementedError

    # -- rules shared by the teachers ---------------------------------------------------
    def present_or_resume(self, prev: str | None) -> str:
        """After answering a question, get back to the topic; otherwise present."""
        return "resume_present" if prev == "respond" else "present"

    def unclear_speech(self, b: BeliefView, prev: str | None) -> bool:
        """The user probably said something, but no reading of it is likely enough.

        Never twice in a row: after one ask_repeat an unclear utterance is let go.
        """
        if prev == "ask_repeat":
            return False
        return b.question_unclear(self.SURE, self.CLEAR) or b.more_unclear(self.SURE, self.CLEAR)

    def answer_politely(self, b: BeliefView) -> str | None:
        """Answer a heard question (P(onTopic) or P(offTopic) >= 0.5) of either kind."""
        if b.on >= self.SURE:
            return "respond_on-topic"
        if b.off >= self.SURE:
            return "respond_off-topic"
        return None

    def wrap_up(self, b: BeliefView, prev: str | None) -> str:
        """Offer questions, then end: ``end`` right after ``offer_questions``."""
        return "end" if prev == "offer_questions" else "offer_questions"

    def offer_more_or_wrap_up(self, b: BeliefView, prev: str | None) -> str:
        """Unsure interest (BORED <= interest < INTERESTED): offer more, else wrap up.

        More is offered at most once in a row, and never in reply to ``offer_questions``:
        offering questions *is* the wrap-up, so when the user then asks nothing (no
        question heard, interest not sure) the teacher ends. Without the second guard a
        visitor who keeps saying no at middling interest is offered more, then
        questions, then more again, … until the turn limit: the one-act guard against
        repeating ``offer_more`` is reset by every ``offer_questions`` in between.
        """
        if b.interest >= self.BORED and prev not in ("offer_more", "offer_questions"):
            return "offer_more"
        return self.wrap_up(b, prev)


class PoliteTeacher(Teacher):
    """Present, offer more when unsure about interest, answer every question.

    1. First turn: ``present``.
    2. Speech unclear, and the previous act was not ``ask_repeat``: ``ask_repeat``.
       Unclear = P(u_quest = nothingSaid) < 0.5 and each of noQuestion, onTopic,
       offTopic < 0.8; or P(u_more = nothingSaid) < 0.5 and each of more, noMore < 0.8.
    3. P(onTopic) >= 0.5: ``respond_on-topic``; P(offTopic) >= 0.5: ``respond_off-topic``.
    4. interest >= 0.7: ``resume_present`` after an answer, else ``present``.
    5. 0.35 <= interest < 0.7 and the previous act was neither ``offer_more`` nor
       ``offer_questions``: ``offer_more``.
    6. Wrap up: ``end`` if the previous act was ``offer_questions``, else
       ``offer_questions`` (a question asked in reply is answered by rule 3 first).

    So a wrap-up, once begun, ends the exhibit: after ``offer_questions`` the teacher
    answers a question (3), presents again if the reply made interest sure (4), and
    otherwise ends (6) — it does not go back to offering more (see
    `Teacher.offer_more_or_wrap_up`).
    """

    name = "polite"

    def rule(self, b: BeliefView, prev: str | None) -> str:
        if prev is None:
            return "present"
        if self.unclear_speech(b, prev):
            return "ask_repeat"
        answer = self.answer_politely(b)
        if answer is not None:
            return answer
        if b.interest >= self.INTERESTED:
            return self.present_or_resume(prev)
        return self.offer_more_or_wrap_up(b, prev)


class StrictTeacher(Teacher):
    """As polite, but refuses off-topic questions and questions asked without permission.

    A question is *permitted* when the previous act was ``offer_questions`` (or an
    ``ask_repeat``, which only follows an offer or an unclear answer).

    1. First turn: ``present``.
    2. P(offTopic) >= 0.5: ``refuse_answer``.
    3. P(onTopic) >= 0.5: ``respond_on-topic`` if permitted, else ``refuse_answer``.
    4. A question is unclear (as polite's rule 2) and not permitted: ``refuse_answer``.
    5. Speech unclear and the previous act was not ``ask_repeat``: ``ask_repeat``.
    6.–8. As polite's rules 4–6 (present / offer_more, never right after
       ``offer_questions`` / wrap up).
    """

    name = "strict"

    def rule(self, b: BeliefView, prev: str | None) -> str:
        if prev is None:
            return "present"
        permitted = prev in ("offer_questions", "ask_repeat")
        if b.off >= self.SURE:
            return "refuse_answer"
        if b.on >= self.SURE:
            return "respond_on-topic" if permitted else "refuse_answer"
        if b.question_unclear(self.SURE, self.CLEAR) and not permitted:
            return "refuse_answer"
        if self.unclear_speech(b, prev):
            return "ask_repeat"
        if b.interest >= self.INTERESTED:
            return self.present_or_resume(prev)
        return self.offer_more_or_wrap_up(b, prev)


class GuessingTeacher(Teacher):
    """Never asks whether the user wants more: presents until interest looks too low.

    1. First turn: ``present``.
    2.–3. As polite (ask_repeat on unclear speech; answer every heard question).
    4. interest >= 0.5: ``resume_present`` after an answer, else ``present``.
    5. Wrap up as polite: ``offer_questions``, and ``end`` right after it.
    """

    name = "guessing"
    GUESS = 0.5

    def rule(self, b: BeliefView, prev: str | None) -> str:
        if prev is None:
            return "present"
        if self.unclear_speech(b, prev):
            return "ask_repeat"
        answer = self.answer_politely(b)
        if answer is not None:
            return answer
        if b.interest >= self.GUESS:
            return self.present_or_resume(prev)
        return self.wrap_up(b, prev)


TEACHERS: dict[str, type[Teacher]] = {
    "polite": PoliteTeacher,
    "strict": StrictTeacher,
    "guessing": GuessingTeacher,
}


def get_teacher(name: str, domain: Domain | None = None) -> Teacher:
    """The scripted teacher "polite", "strict" or "guessing"."""
    if name not in TEACHERS:
        raise ValueError(f"unknown teacher {name!r}; choose from {sorted(TEACHERS)}")
    return TEACHERS[name](domain)
