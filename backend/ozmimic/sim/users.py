"""Rule-based museum visitors (paper, section 5): what a user *does*, not what is heard.

Each simulated user is parameterised by a `UserProfile` of behaviour probabilities. At
`reset()` (one exhibit = one dialog) it samples how many presentations it wants to hear
and how many questions it will ask; once the wanted information has been heard it is
*fulfilled* and behaves as a bored visitor (its answers, attention and unprompted
remarks change). `respond(system_act)` returns the user's true act and attention; the
`Recognizer` (sim/recognizer.py) turns that into what the robot's sensors report.

The act names are the museum domain's (Tables 1 and 2 of the paper).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, fields

import numpy as np

PRESENT_ACTS = ("present", "resume_present")
RESPOND_ACTS = ("respond_on-topic", "respond_off-topic", "refuse_answer")
QUESTION_ACTS = ("ask_on-topic", "ask_off-topic")
USER_TYPES = ("interested", "passive", "chatter")


@dataclass(frozen=True)
class UserProfile:
    """The behaviour of one kind of visitor: 18 probabilities and 3 preference ranges.

    "Interested" below means: has not yet heard as much as it wants; "bored" means
    fulfilled. Every `p_*` field is a probability in [0, 1].
    """

    name: str
    info_min: int  # fewest presentations wanted (sampled uniformly in [min, max])
    info_max: int
    questions_mean: float  # mean (Poisson) number of questions the user wants to ask
    p_on_topic: float  # kind preference: a question is on topic with this probability
    p_attention_interested: float  # attentive (faces the robot) while interested
    p_attention_bored: float  # attentive once fulfilled
    p_answer_offer_more_interested: float  # replies at all to "more?" while interested
    p_yes_offer_more_interested: float  # ...and the reply is yes
    p_answer_offer_more_bored: float  # replies at all to "more?" once fulfilled
    p_no_offer_more_bored: float  # ...and the reply is no
    p_explicit_phrase: float  # says "tell me more"/"stop" rather than a bare yes/no
    p_answer_offer_questions: float  # replies at all to "any questions?"
    p_ask_when_offered: float  # asks straight away (else a bare "yes", then asks)
    p_ask_unprompted_interested: float  # asks without being offered, while interested
    p_ask_unprompted_bored: float  # asks without being offered, once fulfilled
    p_stop_unprompted_bored: float  # says "stop" by itself once fulfilled
    p_more_unprompted_interested: float  # says "tell me more" by itself while interested
    p_repeat_when_asked: float  # repeats the last utterance when asked to rephrase
    p_follow_up: float  # asks the next question right after an answer
    p_drop_questions_when_bored: float  # forgets remaining questions once fulfilled
    p_mumble: float = 0.1  # speaks so quietly or hesitantly that recognition is unsure

    def __post_init__(self) -> None:
        for f in fields(self):
            if f.name.startswith("p_"):
                value = getattr(self, f.name)
                if not 0.0 <= value <= 1.0:
                    raise ValueError(f"{self.name}: {f.name}={value} is not a probability")
        if not 0 <= self.info_min <= self.info_max:
            raise ValueError(f"{self.name}: need 0 <= info_min <= info_max")

    @property
    def behaviour_probabilities(self) -> dict[str, float]:
        return {f.name: getattr(self, f.name) for f in fields(self) if f.name.startswith("p_")}


PROFILES: dict[str, UserProfile] = {
    # Likes to listen to a lot and, when offered, asks only on-topic questions.
    "interested": UserProfile(
        name="interested",
        info_min=4,
        info_max=8,
        questions_mean=2.0,
        p_on_topic=1.0,
        p_attention_interested=0.9,
        p_attention_bored=0.35,
        p_answer_offer_more_interested=0.95,
        p_yes_offer_more_interested=0.95,
        p_answer_offer_more_bored=0.9,
        p_no_offer_more_bored=0.9,
        p_explicit_phrase=0.3,
        p_answer_offer_questions=0.95,
        p_ask_when_offered=0.8,
        p_ask_unprompted_interested=0.12,
        p_ask_unprompted_bored=0.02,
        p_stop_unprompted_bored=0.15,
        p_more_unprompted_interested=0.1,
        p_repeat_when_asked=0.9,
        p_follow_up=0.5,
        p_drop_questions_when_bored=0.1,
    ),
    # Listens to very little and asks no questions at all; often just stays silent.
    "passive": UserProfile(
        name="passive",
        info_min=1,
        info_max=2,
        questions_mean=0.0,
        p_on_topic=0.5,
        p_attention_interested=0.7,
        p_attention_bored=0.1,
        p_answer_offer_more_interested=0.6,
        p_yes_offer_more_interested=0.8,
        p_answer_offer_more_bored=0.6,
        p_no_offer_more_bored=0.95,
        p_explicit_phrase=0.05,
        p_answer_offer_questions=0.6,
        p_ask_when_offered=0.0,
        p_ask_unprompted_interested=0.0,
        p_ask_unprompted_bored=0.0,
        p_stop_unprompted_bored=0.05,
        p_more_unprompted_interested=0.0,
        p_repeat_when_asked=0.5,
        p_follow_up=0.0,
        p_drop_questions_when_bored=1.0,
    ),
    # Wants some but not too much information and asks many, mostly off-topic, questions.
    "chatter": UserProfile(
        name="chatter",
        info_min=2,
        info_max=4,
        questions_mean=3.0,
        p_on_topic=0.2,
        p_attention_interested=0.85,
        p_attention_bored=0.5,
        p_answer_offer_more_interested=0.95,
        p_yes_offer_more_interested=0.9,
        p_answer_offer_more_bored=0.9,
        p_no_offer_more_bored=0.85,
        p_explicit_phrase=0.3,
        p_answer_offer_questions=0.95,
        p_ask_when_offered=0.9,
        p_ask_unprompted_interested=0.25,
        p_ask_unprompted_bored=0.3,
        p_stop_unprompted_bored=0.1,
        p_more_unprompted_interested=0.05,
        p_repeat_when_asked=0.9,
        p_follow_up=0.7,
        p_drop_questions_when_bored=0.0,
    ),
}


@dataclass(frozen=True)
class UserReaction:
    """What the user really did after a system act: one user act, attention, and
    whether it was said clearly (a mumbled utterance leaves the recogniser unsure)."""

    act: str
    attentive: bool
    clear: bool = True


class SimulatedUser:
    """One visitor type; `reset()` starts a new exhibit (dialog), `respond` reacts."""

    def __init__(self, profile: UserProfile, rng: np.random.Generator) -> None:
        self.profile = profile
        self.rng = rng
        self.reset()

    @property
    def name(self) -> str:
        return self.profile.name

    def reset(self) -> None:
        """Sample the information wanted and the questions for a new dialog."""
        p = self.profile
        self.info_wanted = int(self.rng.integers(p.info_min, p.info_max + 1))
        self.questions_left = int(self.rng.poisson(p.questions_mean))
        self.questions_wanted = self.questions_left
        self.presented = 0
        self.questions_asked = 0
        self.pending_question = False  # said a bare "yes" to "any questions?"
        self.last_utterance = "silence"
        self._was_fulfilled = False

    @property
    def fulfilled(self) -> bool:
        return self.presented >= self.info_wanted

    def _chance(self, probability: float) -> bool:
        return bool(self.rng.random() < probability)

    def _ask(self) -> str:
        self.questions_left -= 1
        self.questions_asked += 1
        self.pending_question = False
        return "ask_on-topic" if self._chance(self.profile.p_on_topic) else "ask_off-topic"

    def _yes(self) -> str:
        return "request_more" if self._chance(self.profile.p_explicit_phrase) else "affirm"

    def _no(self) -> str:
        return "request_stop" if self._chance(self.profile.p_explicit_phrase) else "negate"

    def _act(self, system_act: str) -> str:
        p = self.profile
        if system_act == "end":
            return "silence"
        if system_act == "ask_repeat":
            return self.last_utterance if self._chance(p.p_repeat_when_asked) else "silence"
        if self.pending_question and self.questions_left > 0:
            return self._ask()
        bored = self.fulfilled
        if system_act == "offer_more":
            if bored:
                if not self._chance(p.p_answer_offer_more_bored):
                    return "silence"
                return self._no() if self._chance(p.p_no_offer_more_bored) else self._yes()
            if not self._chance(p.p_answer_offer_more_interested):
                return "silence"
            return self._yes() if self._chance(p.p_yes_offer_more_interested) else self._no()
        if system_act == "offer_questions":
            if not self._chance(p.p_answer_offer_questions):
                return "silence"
            if self.questions_left > 0:
                if self._chance(p.p_ask_when_offered):
                    return self._ask()
                self.pending_question = True
                return "affirm"
            return "negate"
        if system_act in RESPOND_ACTS and self.questions_left > 0 and self._chance(p.p_follow_up):
            return self._ask()
        # After a presentation (or an answer): unprompted remarks.
        ask_p = p.p_ask_unprompted_bored if bored else p.p_ask_unprompted_interested
        if self.questions_left > 0 and self._chance(ask_p):
            return self._ask()
        if bored and self._chance(p.p_stop_unprompted_bored):
            return "request_stop"
        if not bored and self._chance(p.p_more_unprompted_interested):
            return "request_more"
        return "silence"

    def respond(self, system_act: str) -> UserReaction:
        """React to the system act just executed."""
        if system_act in PRESENT_ACTS:
            self.presented += 1
        if self.fulfilled and not self._was_fulfilled:
            self._was_fulfilled = True
            if self._chance(self.profile.p_drop_questions_when_bored):
                self.questions_left = 0
        act = self._act(system_act)
        if act != "silence":
            self.last_utterance = act
        p = self.profile
        attentive = self._chance(
            p.p_attention_bored if self.fulfilled else p.p_attention_interested
        )
        clear = act == "silence" or not self._chance(p.p_mumble)
        return UserReaction(act=act, attentive=attentive, clear=clear)


class MixtureUser:
    """Each dialog, a visitor of a type drawn with the given weights."""

    def __init__(
        self,
        rng: np.random.Generator,
        types: Sequence[str] = USER_TYPES,
        weights: Sequence[float] | None = None,
    ) -> None:
        self.rng = rng
        self.users = [SimulatedUser(PROFILES[t], rng) for t in types]
        w = np.ones(len(types)) if weights is None else np.asarray(weights, dtype=float)
        self.weights = w / w.sum()
        self.current = self.users[0]
        self.reset()

    @property
    def name(self) -> str:
        return self.current.name

    def reset(self) -> None:
        self.current = self.users[int(self.rng.choice(len(self.users), p=self.weights))]
        self.current.reset()

    def respond(self, system_act: str) -> UserReaction:
        return self.current.respond(system_act)


User = SimulatedUser | MixtureUser


def make_user(kind: str, rng: np.random.Generator) -> User:
    """A user of kind "interested", "passive", "chatter" or "mixture" (uniform)."""
    if kind == "mixture":
        return MixtureUser(rng)
    if kind not in PROFILES:
        raise ValueError(f"unknown user kind {kind!r}; choose from {[*PROFILES, 'mixture']}")
    return SimulatedUser(PROFILES[kind], rng)


@dataclass(frozen=True)
class UserSchedule:
    """Abrupt changes of user type over a lifetime: `types[i]` from `starts[i]` (1-based).

    The paper's default: interested, then chatter from dialog 201, passive from 401.
    """

    types: tuple[str, ...] = ("interested", "chatter", "passive")
    starts: tuple[int, ...] = (1, 201, 401)

    def __post_init__(self) -> None:
        if len(self.types) != len(self.starts) or not self.starts or self.starts[0] != 1:
            raise ValueError("a schedule needs one start per type, the first at dialog 1")
        if list(self.starts) != sorted(self.starts):
            raise ValueError("schedule starts must increase")

    @classmethod
    def with_changes(
        cls, changes: Sequence[int], types: Sequence[str] | None = None
    ) -> UserSchedule:
        """Types switching *after* the given dialog numbers, e.g. (200, 400)."""
        chosen = tuple(types) if types is not None else cls.types
        return cls(types=chosen, starts=(1, *(c + 1 for c in changes)))

    def type_at(self, dialog: int) -> str:
        """The user type of 1-based dialog number `dialog`."""
        kind = self.types[0]
        for t, start in zip(self.types, self.starts, strict=True):
            if dialog >= start:
                kind = t
        return kind

    def users(self, rng: np.random.Generator) -> Callable[[int], User]:
        """A function from dialog number to a (cached, seeded) user of the right type."""
        cache: dict[str, User] = {}

        def user_for(dialog: int) -> User:
            kind = self.type_at(dialog)
            if kind not in cache:
                cache[kind] = make_user(kind, rng)
            return cache[kind]

        return user_for
