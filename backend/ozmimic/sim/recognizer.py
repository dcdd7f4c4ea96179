"""What a noisy speech recogniser and attention sensor report about a user's reaction.

The robot never sees the simulated user's true act: `Recognizer.observe` returns the
`Evidence` a real robot would post — a hard recognised act or an n-best list with
confidences, and a hard or soft attention cue. Errors follow a confusion structure
(yes↔"tell me more", no↔"stop", on-↔off-topic questions, speech↔silence), and wrong
hypotheses come with lower confidence, as with real recognisers.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ozmimic.belief import Evidence
from ozmimic.sim.users import UserReaction

# The act a misrecognition most likely turns an utterance into.
CONFUSABLE: dict[str, tuple[str, ...]] = {
    "affirm": ("request_more", "negate"),
    "negate": ("request_stop", "affirm"),
    "request_more": ("affirm", "request_stop"),
    "request_stop": ("negate", "request_more"),
    "ask_on-topic": ("ask_off-topic", "request_more"),
    "ask_off-topic": ("ask_on-topic", "affirm"),
}
SPOKEN_ACTS = tuple(CONFUSABLE)
# The readings an unsure recogniser hesitates between: ones that *mean* different things
# (yes vs no, on- vs off-topic), not synonyms.
UNSURE_BETWEEN: dict[str, tuple[str, str]] = {
    "affirm": ("negate", "ask_on-topic"),
    "negate": ("affirm", "ask_off-topic"),
    "request_more": ("request_stop", "ask_on-topic"),
    "request_stop": ("request_more", "ask_off-topic"),
    "ask_on-topic": ("ask_off-topic", "negate"),
    "ask_off-topic": ("ask_on-topic", "affirm"),
}


@dataclass
class Recognizer:
    """Turns a `UserReaction` into `Evidence`.

    - `mode`: ``"hard"`` reports only the top hypothesis; ``"nbest"`` a distribution
      over the top hypotheses with their confidences.
    - `word_accuracy`: P(top hypothesis = the spoken act) for speech.
    - `silence_false_alarm`: P(silence is heard as some utterance).
    - `missed_speech`: P(an utterance is not heard at all).
    - `attention_accuracy`: P(the hard attention cue is right); in n-best mode the cue
      is a probability drawn around the truth with the same mean accuracy.
    - `unsure_when_right`, `unsure_when_wrong`: P(an n-best list is *unsure*, i.e. has a
      low top confidence) for a right and a wrong top hypothesis.
    """

    rng: np.random.Generator
    mode: str = "nbest"
    word_accuracy: float = 0.85
    silence_false_alarm: float = 0.04
    missed_speech: float = 0.05
    attention_accuracy: float = 0.8
    unsure_when_right: float = 0.05
    unsure_when_wrong: float = 0.8

    def __post_init__(self) -> None:
        if self.mode not in ("hard", "nbest"):
            raise ValueError(f"mode must be 'hard' or 'nbest', not {self.mode!r}")

    def _heard(self, act: str, clear: bool = True) -> tuple[str, bool]:
        """The top hypothesis and whether it is right (mumbling halves the accuracy)."""
        if act == "silence":
            if self.rng.random() < self.silence_false_alarm:
                return str(self.rng.choice(SPOKEN_ACTS)), False
            return "silence", True
        if self.rng.random() < self.missed_speech:
            return "silence", False
        if self.rng.random() < (self.word_accuracy if clear else self.word_accuracy / 2):
            return act, True
        alternatives = CONFUSABLE[act]
        return (alternatives[0] if self.rng.random() < 0.8 else alternatives[1]), False

    def _nbest(self, top: str, correct: bool, act: str, clear: bool = True) -> dict[str, float]:
        """Confidences are bimodal, as a recogniser's usually are: most hypotheses are
        *clear* (top confidence 0.8–0.99); a misrecognition, a false alarm, and a few
        right hypotheses are *unsure* (three readings, the top one at 0.34–0.42)."""
        if top == "silence":
            return {"silence": 1.0} if correct else {"silence": 0.7, act: 0.3}
        unsure_p = self.unsure_when_right if correct else self.unsure_when_wrong
        if not clear:
            unsure_p = 1.0
        if self.rng.random() < unsure_p:
            # Speech was detected, but three readings of it are about equally likely.
            others = [a for a in (act, *UNSURE_BETWEEN[top]) if a not in (top, "silence")]
            confidence = float(self.rng.uniform(0.34, 0.42))
            dist = {top: confidence, others[0]: confidence * float(self.rng.uniform(0.75, 0.95))}
            dist[others[1]] = confidence * float(self.rng.uniform(0.4, 0.7))
        else:
            runner_up = CONFUSABLE[top][0] if correct else act
            if runner_up in (top, "silence"):
                runner_up = CONFUSABLE[top][1]
            confidence = 0.8 + 0.19 * float(self.rng.beta(5, 1.5))
            dist = {top: confidence, runner_up: (1.0 - confidence) * 0.8}
            dist["silence"] = max(1.0 - sum(dist.values()), 0.0)
        total = sum(dist.values())
        return {k: v / total for k, v in dist.items() if v > 0.0}

    def _attention(self, attentive: bool) -> bool | float:
        if self.mode == "hard":
            right = self.rng.random() < self.attention_accuracy
            return attentive if right else not attentive
        p_true = float(self.rng.beta(8, 2))  # mean 0.8 = attention_accuracy by default
        return round(p_true if attentive else 1.0 - p_true, 6)

    def observe(self, reaction: UserReaction, system_act: str) -> Evidence:
        """The evidence the robot posts after executing `system_act`."""
        top, correct = self._heard(reaction.act, reaction.clear)
        if self.mode == "hard":
            user_act: str | dict[str, float] = top
        else:
            user_act = self._nbest(top, correct, reaction.act, reaction.clear)
        return Evidence(user_act=user_act, attention=self._attention(reaction.attentive))
