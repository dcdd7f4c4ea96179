"""The value objects of a validated dialog domain (see `loader.load_domain`)."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from types import MappingProxyType

import numpy as np

PREVIOUS_PREFIX = "prev."
VARIABLE_KINDS = ("action", "goal", "user_action", "history", "observation")


class DomainError(ValueError):
    """A domain file is invalid; the message names the file, the variable and the problem."""


@dataclass(frozen=True)
class SummaryAct:
    """A state of the DBN action node: several dialog acts share one summary act."""

    id: int
    name: str
    description: str = ""


@dataclass(frozen=True)
class SystemAct:
    """A dialog act the robot can execute (one row of the paper's Table 1)."""

    name: str
    action_class: str
    summary: int
    label: str
    shortcut: str
    description: str = ""
    # Supervised autonomy: the server proposes the policy's act and commits it after a
    # countdown (`countdown_seconds`; None: the settings' default) unless a wizard
    # decides first; "confirm" acts (irreversible ones, like ending) wait for a wizard.
    supervised: str = "countdown"
    countdown_seconds: float | None = None


@dataclass(frozen=True)
class UserAct:
    """A dialog act of the user (Table 2) and the observation values it produces.

    `observation` maps a context (the system dialog act just executed, or "default")
    to observation values; speech observations not named there are the empty value.
    """

    name: str
    description: str = ""
    observation: Mapping[str, Mapping[str, str]] = field(default_factory=dict)


@dataclass(frozen=True, eq=False)
class Variable:
    """One DBN variable of a slice.

    `parents` may name variables of the previous slice as ``prev.<name>``. `cpd` has
    shape ``(*parent_cardinalities, len(states))`` with the last axis summing to one
    (None for the action node, which is always observed). `initial` is the
    distribution before the first turn (goal, user-action and history variables).
    """

    name: str
    kind: str
    states: tuple[str, ...]
    parents: tuple[str, ...] = ()
    learnable: bool = False
    cpd: np.ndarray | None = None
    initial: np.ndarray | None = None
    rule: str | None = None
    empty: str | None = None

    @property
    def cardinality(self) -> int:
        return len(self.states)

    @property
    def is_hidden(self) -> bool:
        """Hidden in every slice: neither the executed act nor an observation."""
        return self.kind in ("goal", "user_action", "history")


@dataclass(frozen=True)
class PanelButton:
    """One button of the wizard's panel: a concrete text for one dialog act."""

    id: str
    act: str
    text: str
    shortcut: str | None = None


@dataclass(frozen=True)
class PanelGroup:
    """A titled group of panel buttons, usually the buttons of one summary act."""

    title: str
    summary: int | None
    buttons: tuple[PanelButton, ...]


@dataclass(frozen=True, eq=False)
class Domain:
    """A validated dialog domain: acts, observation mapping, DBN variables, CPDs, panel."""

    name: str
    description: str
    summary_acts: tuple[SummaryAct, ...]
    system_acts: tuple[SystemAct, ...]
    user_acts: tuple[UserAct, ...]
    variables: Mapping[str, Variable]
    panel: tuple[PanelGroup, ...]
    end_act: str
    source: str = "<memory>"

    def __post_init__(self) -> None:
        object.__setattr__(self, "variables", MappingProxyType(dict(self.variables)))

    @property
    def system_act_names(self) -> tuple[str, ...]:
        return tuple(act.name for act in self.system_acts)

    @property
    def user_act_names(self) -> tuple[str, ...]:
        return tuple(act.name for act in self.user_acts)

    @property
    def summary_act_names(self) -> tuple[str, ...]:
        return tuple(act.name for act in self.summary_acts)

    def system_act(self, name: str) -> SystemAct:
        for act in self.system_acts:
            if act.name == name:
                return act
        raise KeyError(f"unknown system act {name!r}; known: {', '.join(self.system_act_names)}")

    def user_act(self, name: str) -> UserAct:
        for act in self.user_acts:
            if act.name == name:
                return act
        raise KeyError(f"unknown user act {name!r}; known: {', '.join(self.user_act_names)}")

    def summary_of(self, act_name: str) -> int:
        """The summary act id (1-based) of a system dialog act."""
        return self.system_act(act_name).summary

    def summary_name_of(self, act_name: str) -> str:
        """The summary act name of a system dialog act: the state of the DBN node `a`."""
        summary = self.summary_of(act_name)
        return next(act.name for act in self.summary_acts if act.id == summary)

    def observation_for(self, user_act: str, system_act: str | None) -> dict[str, str]:
        """Observation values a user act produces right after `system_act` was executed.

        Speech observation variables not in the result take their empty value.
        """
        mapping = self.user_act(user_act).observation
        if system_act is not None and system_act in mapping:
            return dict(mapping[system_act])
        return dict(mapping.get("default", {}))

    @property
    def action_variable(self) -> Variable:
        return next(v for v in self.variables.values() if v.kind == "action")

    def variables_of_kind(self, kind: str) -> tuple[Variable, ...]:
        return tuple(v for v in self.variables.values() if v.kind == kind)

    @property
    def speech_observations(self) -> tuple[str, ...]:
        """Observation variables of a user-action variable: the ones user acts set.

        The others (like the attention cue) are sensor cues given separately.
        """
        return tuple(
            v.name
            for v in self.variables_of_kind("observation")
            if any(self.variables[p].kind == "user_action" for p in v.parents)
        )

    def __repr__(self) -> str:
        return (
            f"Domain(name={self.name!r}, system_acts={len(self.system_acts)}, "
            f"user_acts={len(self.user_acts)}, variables={list(self.variables)})"
        )
