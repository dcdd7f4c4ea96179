"""Draw synthetic dialogs from the DBN itself (for EM tests and benchmarks).

This is the model's own generative story, not a user simulator: the rule-based
simulator of the paper lives in `ozmimic.sim`.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from ozmimic.belief.evidence import Evidence
from ozmimic.belief.learning import DialogRecord
from ozmimic.belief.model import DialogModel
from ozmimic.domain import PREVIOUS_PREFIX

ActChooser = Callable[[np.random.Generator, int, str | None], str]


@dataclass(frozen=True)
class SampledDialog:
    """A sampled dialog: what the robot saw (`record`) and the hidden truth per turn."""

    record: DialogRecord
    hidden: list[dict[str, str]]
    observed: list[dict[str, str]]


def uniform_acts(domain_acts: Sequence[str]) -> ActChooser:
    """An act chooser that picks every dialog act equally often (but never `end` early)."""

    def choose(rng: np.random.Generator, turn: int, previous: str | None) -> str:
        return domain_acts[int(rng.integers(len(domain_acts)))]

    return choose


def sample_dialogs(
    model: DialogModel,
    n_dialogs: int,
    n_turns: int,
    seed: int = 0,
    choose_act: ActChooser | None = None,
) -> list[SampledDialog]:
    """Sample `n_dialogs` dialogs of `n_turns` turns with hard observations.

    Acts come from `choose_act(rng, turn, previous_act)` (uniform over the dialog acts
    by default, so that every summary act is well represented).
    """
    rng = np.random.default_rng(seed)
    choose = choose_act or uniform_acts(model.domain.system_act_names)
    result = []
    for _ in range(n_dialogs):
        visitor = ModelVisitor(model, rng)
        acts: list[str] = []
        evidence: list[Evidence | None] = []
        hidden: list[dict[str, str]] = []
        observed: list[dict[str, str]] = []
        last: str | None = None
        for turn in range(1, n_turns + 1):
            act = choose(rng, turn, last)
            evidence.append(visitor.respond(act))
            acts.append(act)
            hidden.append(visitor.hidden)
            observed.append(visitor.observed)
            last = act
        result.append(SampledDialog(DialogRecord(acts, evidence), hidden, observed))
    return result


class ModelVisitor:
    """A visitor drawn from θ, one turn at a time: the paper's section 4 step 3
    ("generate more dialogs by sampling the model"), with the acts chosen by whoever is
    driving (a wizard in the console's teaching mode, a scripted chooser in
    `sample_dialogs`). `hidden` and `observed` are the states of the last turn."""

    def __init__(self, model: DialogModel, rng: np.random.Generator) -> None:
        self.model = model
        self.rng = rng
        self._order = _topological(model)
        # inverse-CDF draws: rng.choice(p=...) costs ~20 µs a call, this a fraction of it
        self._cumulative = {name: np.cumsum(cpd, axis=-1) for name, cpd in model.cpds.items()}
        self._previous = {name: _draw(rng, np.cumsum(dist)) for name, dist in model.initial.items()}
        self.hidden: dict[str, str] = {}
        self.observed: dict[str, str] = {}

    def respond(self, act: str) -> Evidence:
        """Draw this turn's hidden and observed states after `act`; what the robot sees."""
        domain = self.model.domain
        action = domain.action_variable.name
        current: dict[str, int] = {action: domain.summary_of(act) - 1}
        for name in self._order:
            var = domain.variables[name]
            index = tuple(
                self._previous[p.removeprefix(PREVIOUS_PREFIX)]
                if p.startswith(PREVIOUS_PREFIX)
                else current[p]
                for p in var.parents
            )
            current[name] = _draw(self.rng, self._cumulative[name][index])
        states = {n: domain.variables[n].states[i] for n, i in current.items() if n != action}
        self.hidden = {n: s for n, s in states.items() if domain.variables[n].is_hidden}
        self.observed = {
            n: s for n, s in states.items() if domain.variables[n].kind == "observation"
        }
        self._previous = current
        return _as_evidence(self.observed)


def _draw(rng: np.random.Generator, cumulative: np.ndarray) -> int:
    return min(int(np.searchsorted(cumulative, rng.random(), side="right")), len(cumulative) - 1)


def _as_evidence(observed: dict[str, str]) -> Evidence:
    rest = {n: v for n, v in observed.items() if n not in ("o_more", "o_quest", "o_att")}
    attention = observed.get("o_att")
    return Evidence(
        o_more=observed.get("o_more"),
        o_quest=observed.get("o_quest"),
        attention=None if attention is None else attention == "true",
        observations=rest,
    )


def _topological(model: DialogModel) -> list[str]:
    domain = model.domain
    order: list[str] = []
    pending = [n for n in model.cpds]
    while pending:
        for name in pending:
            parents = [
                p
                for p in domain.variables[name].parents
                if not p.startswith(PREVIOUS_PREFIX) and p != domain.action_variable.name
            ]
            if all(p in order for p in parents):
                order.append(name)
                pending.remove(name)
                break
    return order
