"""Dialogs sampled from the DBN itself (section 4, step 3: "sample the model").

`ModelEnvironment` is an `Environment`: for each executed act it draws one slice of the
two-slice network by ancestral sampling under θ and reports the observation variables
as hard evidence — or, given a `Recognizer`, turns the sampled user action into a user
act and reports what that recogniser would hear (n-best lists like the real robot's).
With a teacher choosing the acts this "reinforces the teacher policy": it visits the
beliefs the teacher's rules lead to, as often as wanted.
"""

from __future__ import annotations

import numpy as np

from ozmimic.belief import DialogModel, Evidence
from ozmimic.domain import PREVIOUS_PREFIX
from ozmimic.sim.recognizer import Recognizer
from ozmimic.sim.users import UserReaction

ATTENTION = "o_att"
# How often a sampled utterance is mumbled (the recogniser is then unsure): more often
# than real users do, so the sampled dialogs cover the ask_repeat boundary densely.
MUMBLE = 0.3


def museum_user_act(u_more: str, u_quest: str, system_act: str) -> str:
    """The museum user act that expresses a sampled (u_more, u_quest) pair."""
    if u_quest in ("onTopic", "offTopic"):
        return "ask_on-topic" if u_quest == "onTopic" else "ask_off-topic"
    if u_quest == "noQuestion":
        return "negate"
    if u_more == "more":
        return "affirm" if system_act == "offer_more" else "request_more"
    if u_more == "noMore":
        return "negate" if system_act == "offer_more" else "request_stop"
    return "silence"


def _slice_order(model: DialogModel) -> list[str]:
    """Variables of one slice, parents (same slice) before children."""
    variables = model.domain.variables
    order: list[str] = []
    pending = [name for name in variables if variables[name].kind != "action"]
    while pending:
        for name in pending:
            same_slice = [
                p
                for p in variables[name].parents
                if not p.startswith(PREVIOUS_PREFIX) and variables[p].kind != "action"
            ]
            if all(p in order for p in same_slice):
                order.append(name)
                pending.remove(name)
                break
        else:
            raise ValueError("the slice's variables have a cycle")
    return order


class ModelEnvironment:
    """Ancestral sampling of dialogs from θ; observations become hard `Evidence`."""

    def __init__(
        self,
        model: DialogModel,
        rng: np.random.Generator,
        recognizer: Recognizer | None = None,
        mumble: float = MUMBLE,
    ) -> None:
        if not 0.0 <= mumble <= 1.0:
            raise ValueError("mumble must be a probability")
        self.model = model
        self.rng = rng
        self.recognizer = recognizer
        self.mumble = mumble
        self.domain = model.domain
        self.order = _slice_order(model)
        self.action = self.domain.action_variable
        self.values: dict[str, int] = {}

    def _draw(self, p: np.ndarray) -> int:
        # Inverse-CDF sampling: rng.choice re-validates p on every call and is ~20x slower.
        cdf = np.cumsum(p)
        return min(int(np.searchsorted(cdf, self.rng.random() * cdf[-1], side="right")), p.size - 1)

    def reset(self, dialog: int) -> str | None:
        """Draw slice 0 (goals, histories, user acts) from the initial distributions."""
        self.values = {name: self._draw(initial) for name, initial in self.model.initial.items()}
        return "model"

    def observe(self, act: str) -> Evidence:
        """Draw the next slice after `act`; report its observation variables."""
        summary = self.domain.summary_name_of(act)
        current: dict[str, int] = {self.action.name: self.action.states.index(summary)}
        previous = self.values
        for name in self.order:
            var = self.domain.variables[name]
            index = []
            for parent in var.parents:
                if parent.startswith(PREVIOUS_PREFIX):
                    index.append(previous[parent.removeprefix(PREVIOUS_PREFIX)])
                else:
                    index.append(current[parent])
            current[name] = self._draw(self.model.cpds[name][tuple(index)])
        self.values = current
        if self.recognizer is not None:
            return self._recognised(current, act)
        observed: dict[str, str] = {}
        for var in self.domain.variables_of_kind("observation"):
            observed[var.name] = var.states[current[var.name]]
        extra = {k: v for k, v in observed.items() if k not in ("o_more", "o_quest", ATTENTION)}
        return Evidence(
            attention=observed[ATTENTION] == "true" if ATTENTION in observed else None,
            o_more=observed.get("o_more"),
            o_quest=observed.get("o_quest"),
            observations=extra,
        )

    def _recognised(self, current: dict[str, int], act: str) -> Evidence:
        """The sampled user action as a user act, heard through the recogniser."""
        assert self.recognizer is not None
        variables = self.domain.variables
        u_more = variables["u_more"].states[current["u_more"]]
        u_quest = variables["u_quest"].states[current["u_quest"]]
        user_act = museum_user_act(u_more, u_quest, act)
        attentive = variables[ATTENTION].states[current[ATTENTION]] == "true"
        clear = user_act == "silence" or self.rng.random() >= self.mumble
        heard = self.recognizer.observe(UserReaction(user_act, attentive, clear), act)
        # o_att was sampled through the observation model already: report it as is.
        return Evidence(user_act=heard.user_act, attention=attentive)
