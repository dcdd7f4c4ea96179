"""Dialogs sampled from the DBN itself (section 4, step 3: "sample the model").

`ModelEnvironment` is an `Environment`: for each executed act it draws one slice of the
two-slice network by ancestral sampling under θ and reports the observation variables
as hard evidence. With a teacher choosing the acts this "reinforces the teacher
policy": it visits the beliefs the teacher's rules lead to, as often as wanted.
"""

from __future__ import annotations

import numpy as np

from ozmimic.belief import DialogModel, Evidence
from ozmimic.domain import PREVIOUS_PREFIX

ATTENTION = "o_att"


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

    def __init__(self, model: DialogModel, rng: np.random.Generator) -> None:
        self.model = model
        self.rng = rng
        self.domain = model.domain
        self.order = _slice_order(model)
        self.action = self.domain.action_variable
        self.values: dict[str, int] = {}

    def _draw(self, p: np.ndarray) -> int:
        return int(self.rng.choice(p.size, p=p / p.sum()))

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
