"""What the robot perceived in one turn, and its likelihood over the observation joint."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ozmimic.belief.compiled import SliceLayout
from ozmimic.domain import Domain

PROBABILITY_TOLERANCE = 1e-6
ATTENTION_VARIABLE = "o_att"

SoftValue = str | Mapping[str, float]


@dataclass(frozen=True)
class Evidence:
    """The observations of one turn; every field may be missing (likelihood 1).

    - `user_act`: the recognised user dialog act, or an n-best list
      ``{"affirm": 0.7, "negate": 0.3}`` (soft evidence; must sum to 1). It is mapped
      to the speech observations through the domain's observation mapping for the
      system act just executed.
    - `attention`: the attention cue, hard (True/False) or P(o_att = true).
    - `o_more`, `o_quest`: a speech observation given directly, hard or as a
      distribution over its states; it overrides the user-act mapping for that variable.
    - `observations`: the same for any other observation variable of the domain.
    """

    user_act: SoftValue | None = None
    attention: bool | float | None = None
    o_more: SoftValue | None = None
    o_quest: SoftValue | None = None
    observations: Mapping[str, SoftValue] = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        """JSON-able form (missing fields omitted)."""
        data: dict[str, Any] = {}
        for key in ("user_act", "attention", "o_more", "o_quest"):
            value = getattr(self, key)
            if value is not None:
                data[key] = dict(value) if isinstance(value, Mapping) else value
        if self.observations:
            data["observations"] = {
                k: dict(v) if isinstance(v, Mapping) else v for k, v in self.observations.items()
            }
        return data

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> Evidence:
        unknown = set(data) - {"user_act", "attention", "o_more", "o_quest", "observations"}
        if unknown:
            raise ValueError(f"unknown evidence fields {sorted(unknown)}")
        return cls(
            user_act=data.get("user_act"),
            attention=data.get("attention"),
            o_more=data.get("o_more"),
            o_quest=data.get("o_quest"),
            observations=dict(data.get("observations") or {}),
        )

    @property
    def is_empty(self) -> bool:
        return (
            self.user_act is None
            and self.attention is None
            and self.o_more is None
            and self.o_quest is None
            and not self.observations
        )


class EvidenceEncoder:
    """Turns `Evidence` into the virtual-evidence likelihood λ over the observation joint.

    From an n-best list, λ(o) = Σ p(act) over the acts that map to the observation
    values o after the executed system act: over the speech observations this need not
    factorise, which is why the filter keeps the exact joint (see `BeliefTracker`).
    The observation joint lists the speech observations first, so λ is the outer
    product of λ over the speech joint and λ over the other cues.
    """

    def __init__(self, domain: Domain, layout: SliceLayout) -> None:
        self.domain = domain
        observed = layout.observed
        speech_names = set(domain.speech_observations)
        self.speech = tuple(v for v in observed if v.name in speech_names)
        self.cues = tuple(v for v in observed if v.name not in speech_names)
        if tuple(observed) != (*self.speech, *self.cues):
            raise ValueError("the slice layout must list speech observations first")
        self.speech_shape = tuple(v.cardinality for v in self.speech)
        self.speech_size = int(np.prod(self.speech_shape))
        self.cue_size = int(np.prod([v.cardinality for v in self.cues]))
        self.names = {v.name for v in observed}
        self._speech_axis = {v.name: i for i, v in enumerate(self.speech)}
        self._cue_position = {v.name: i for i, v in enumerate(self.cues)}
        self._system_acts = set(domain.system_act_names)
        self._user_acts = domain.user_act_names
        self._cell: dict[tuple[str | None, str], int] = {}
        for system_act in (None, *domain.system_act_names):
            for user_act in domain.user_act_names:
                values = domain.observation_for(user_act, system_act)
                cell = []
                for var in self.speech:
                    empty = var.empty if var.empty is not None else var.states[0]
                    cell.append(var.states.index(values.get(var.name, empty)))
                flat = int(np.ravel_multi_index(cell, self.speech_shape)) if cell else 0
                self._cell[(system_act, user_act)] = flat
        self._speech_ones = np.ones(self.speech_size)
        self._cue_ones = np.ones(self.cue_size)
        self._one_hot = np.eye(self.speech_size)
        attention = self._cue_position.get(ATTENTION_VARIABLE)
        self._binary_attention = (
            len(self.cues) == 1
            and attention is not None
            and self.cues[0].states == ("false", "true")
        )

    def likelihood(self, evidence: Evidence, system_act: str | None) -> np.ndarray:
        """λ over the observation joint, flattened in C order (a fresh array)."""
        simple = evidence.o_more is None and evidence.o_quest is None and not evidence.observations
        fields = None if simple else self._fields(evidence)
        speech = self._speech_likelihood(evidence, system_act, fields)
        cues = self._cue_likelihood(evidence, fields)
        return np.outer(speech, cues).ravel()

    def _speech_likelihood(
        self,
        evidence: Evidence,
        system_act: str | None,
        fields: list[tuple[str, SoftValue]] | None,
    ) -> np.ndarray:
        context = system_act if system_act in self._system_acts else None
        user_act = evidence.user_act
        if user_act is None:
            lam = self._speech_ones
        elif isinstance(user_act, str):
            if user_act not in self._user_acts:
                _distribution("user_act", user_act, self._user_acts)  # raises the error
            lam = self._one_hot[self._cell[(context, user_act)]]
        else:
            lam = np.zeros(self.speech_size)
            for act, p in _distribution("user_act", user_act, self._user_acts).items():
                lam[self._cell[(context, act)]] += p
        overrides = [(n, v) for n, v in fields or () if n in self._speech_axis]
        if not overrides:
            return lam
        joint = lam.reshape(self.speech_shape)
        for name, value in overrides:
            axis = self._speech_axis[name]
            var = self.speech[axis]
            dist = _distribution(name, value, var.states)
            if user_act is not None:
                joint = joint.sum(axis=axis, keepdims=True)
            else:
                joint = np.take(joint, [0], axis=axis)  # all ones along the axis
            view = [1] * len(self.speech_shape)
            view[axis] = var.cardinality
            joint = joint * np.array([dist.get(s, 0.0) for s in var.states]).reshape(view)
        return np.ascontiguousarray(np.broadcast_to(joint, self.speech_shape)).ravel()

    def _cue_likelihood(
        self, evidence: Evidence, all_fields: list[tuple[str, SoftValue]] | None
    ) -> np.ndarray:
        attention = evidence.attention
        if all_fields is None:
            if attention is None:
                return self._cue_ones
            if (
                self._binary_attention
                and isinstance(attention, float | int)
                and not isinstance(attention, bool)
                and 0.0 <= attention <= 1.0
            ):
                return np.array([1.0 - attention, attention], dtype=float)
            all_fields = self._fields(evidence)
        fields = [(n, v) for n, v in all_fields if n not in self._speech_axis]
        if not fields:
            return self._cue_ones
        factors = [np.ones(v.cardinality) for v in self.cues]
        for name, value in fields:
            var = self.cues[self._cue_position[name]]
            dist = _distribution(name, value, var.states)
            factors[self._cue_position[name]] = np.array([dist.get(s, 0.0) for s in var.states])
        lam = factors[0]
        for factor in factors[1:]:
            lam = np.outer(lam, factor).ravel()
        return lam

    def _fields(self, evidence: Evidence) -> list[tuple[str, SoftValue]]:
        fields: dict[str, SoftValue] = dict(evidence.observations)
        for name in ("o_more", "o_quest"):
            value = getattr(evidence, name)
            if value is not None:
                if name in fields:
                    raise ValueError(f"evidence gives {name!r} twice")
                fields[name] = value
        if evidence.attention is not None:
            if ATTENTION_VARIABLE in fields:
                raise ValueError("evidence gives the attention cue twice")
            fields[ATTENTION_VARIABLE] = _attention(evidence.attention)
        for name in fields:
            if name not in self.names:
                raise ValueError(
                    f"evidence field {name!r}: not an observation variable of domain "
                    f"{self.domain.name!r} (known: {', '.join(sorted(self.names))})"
                )
        return list(fields.items())


def _attention(value: bool | float) -> SoftValue:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int | float) and 0.0 <= float(value) <= 1.0:
        return {"false": 1.0 - float(value), "true": float(value)}
    raise ValueError(f"evidence field 'attention': must be a bool or a probability, got {value!r}")


def _distribution(name: str, value: SoftValue, states: tuple[str, ...]) -> dict[str, float]:
    if isinstance(value, str):
        if value not in states:
            raise ValueError(
                f"evidence field {name!r}: unknown value {value!r} (one of {', '.join(states)})"
            )
        return {value: 1.0}
    if not isinstance(value, Mapping) or not value:
        raise ValueError(f"evidence field {name!r}: expected a value or a distribution")
    dist: dict[str, float] = {}
    for key, p in value.items():
        if key not in states:
            raise ValueError(
                f"evidence field {name!r}: unknown value {key!r} (one of {', '.join(states)})"
            )
        if isinstance(p, bool) or not isinstance(p, int | float) or not 0.0 <= p <= 1.0:
            raise ValueError(f"evidence field {name!r}: {key!r} has probability {p!r}")
        dist[key] = float(p)
    total = sum(dist.values())
    if abs(total - 1.0) > PROBABILITY_TOLERANCE:
        raise ValueError(f"evidence field {name!r}: probabilities sum to {total:.9g}, not 1")
    return dist
