"""What the robot perceived in one turn (o_t), in each of its forms, translated here only.

- **wire**: the robot contract's JSON body, ``{"turn": t, "user_act": "affirm" |
  [{"act": "affirm", "p": 0.7}, …], "attention": true | 0.8, "o_more": "v" | {"v": p},
  "o_quest": …}``, every field but ``turn`` optional;
- **stored**: ``Turn.observation``, the wire form without ``turn`` and without absent
  fields, plus the context fields (``transcript``: what the recogniser heard, as text),
  which are shown to people and exported but are never evidence. ``{}`` is an observation
  of nothing (nothing heard, nothing seen): valid, and
  decoded as the empty ``Evidence``. Only ``None`` (a turn not observed yet) is missing;
- **evidence**: ``ozmimic.belief.Evidence``, the filter's input (an n-best list as
  ``{act: p}``);
- **CSV cells**: one column per field, a list or a distribution as JSON text (WoZ logs).

Unknown keys of a stored observation are ignored, so rows written by older versions decode.
"""

from __future__ import annotations

import json
from collections.abc import Mapping
from typing import TYPE_CHECKING, Any

from ozmimic.errors import InvalidInput

if TYPE_CHECKING:
    from ozmimic.belief import Evidence
    from ozmimic.domain import Domain

__all__ = [
    "CONTEXT_FIELDS",
    "OBSERVATION_FIELDS",
    "CellError",
    "check_evidence",
    "csv_cells",
    "evidence_fields",
    "evidence_of",
    "stored_observation",
    "stored_of_csv",
    "stored_of_evidence",
    "stored_of_wire",
    "wire_observation",
]

OBSERVATION_FIELDS = ("user_act", "attention", "o_more", "o_quest")
# Stored with the observation for the people who read it (console, review, exports); the
# belief filter never sees them: evidence is built from OBSERVATION_FIELDS only.
CONTEXT_FIELDS = ("transcript",)
_TRUE, _FALSE = frozenset({"true", "1", "yes"}), frozenset({"false", "0", "no"})


class CellError(ValueError):
    """A CSV cell that holds no value of its column."""


def stored_observation(
    *,
    user_act: str | Mapping[str, float] | None = None,
    attention: bool | float | None = None,
    o_more: str | Mapping[str, float] | None = None,
    o_quest: str | Mapping[str, float] | None = None,
) -> dict[str, Any]:
    """The stored form of these fields (an n-best ``{act: p}`` becomes ``[{act, p}]``)."""
    stored: dict[str, Any] = {}
    if isinstance(user_act, Mapping):
        stored["user_act"] = [{"act": act, "p": p} for act, p in user_act.items()]
    elif user_act is not None:
        stored["user_act"] = user_act
    for name, value in (("attention", attention), ("o_more", o_more), ("o_quest", o_quest)):
        if value is not None:
            stored[name] = dict(value) if isinstance(value, Mapping) else value
    return stored


def stored_of_evidence(evidence: Evidence) -> dict[str, Any]:
    """An ``Evidence`` as stored. The robot contract has no field for the domain's other
    observation variables (``Evidence.observations``): they are left out."""
    return stored_observation(
        user_act=evidence.user_act,
        attention=evidence.attention,
        o_more=evidence.o_more,
        o_quest=evidence.o_quest,
    )


def wire_observation(turn: int, stored: Mapping[str, Any]) -> dict[str, Any]:
    """The body of ``POST …/observations`` reporting ``stored`` for ``turn``."""
    return {"turn": turn, **stored}


def stored_of_wire(wire: Mapping[str, Any]) -> dict[str, Any]:
    """A (validated) wire body, JSON-dumped, as stored: no ``turn``, no absent field."""
    names = (*OBSERVATION_FIELDS, *CONTEXT_FIELDS)
    return {name: wire[name] for name in names if wire.get(name) is not None}


def evidence_fields(stored: Mapping[str, Any] | None) -> dict[str, Any]:
    """A stored observation in ``Evidence.from_dict`` form (``None``, not observed: ``{}``)."""
    if stored is None:
        return {}
    fields: dict[str, Any] = {}
    for name in OBSERVATION_FIELDS:
        value = stored.get(name)
        if value is None:
            continue
        if name == "user_act" and isinstance(value, list):
            value = {item["act"]: item["p"] for item in value}
        elif name == "attention" and not isinstance(value, bool):
            value = float(value)
        if isinstance(value, Mapping):
            value = _renormalised(value)
        fields[name] = value
    return fields


def _renormalised(distribution: Mapping[str, Any]) -> dict[str, float]:
    """The contract accepts a distribution summing to 1 ± 1e-3 (a robot rounds to a few
    digits); the filter wants 1 to 1e-6, so it gets the list divided by its sum."""
    total = sum(float(p) for p in distribution.values())
    if total <= 0:
        return {k: float(p) for k, p in distribution.items()}
    return {k: float(p) / total for k, p in distribution.items()}


def evidence_of(stored: Mapping[str, Any] | None) -> Evidence:
    """The ``Evidence`` of a stored (or wire) observation; ``{}`` is the empty Evidence."""
    # Imported here: the robot client encodes observations without loading numpy.
    from ozmimic.belief import Evidence

    return Evidence.from_dict(evidence_fields(stored))


def check_evidence(evidence: Evidence, domain: Domain) -> None:
    """Refuse a user act or an observation value the domain does not know, naming the field
    as the wire form spells it (``user_act[1].act`` for the second n-best entry)."""
    user_act = evidence.user_act
    if isinstance(user_act, Mapping):
        for index, act in enumerate(user_act):
            _check_user_act(act, f"user_act[{index}].act", domain)
    elif user_act is not None:
        _check_user_act(user_act, "user_act", domain)
    for name in ("o_more", "o_quest"):
        value = getattr(evidence, name)
        states = domain.variables[name].states
        for state in [value] if isinstance(value, str) else (value or {}):
            if state not in states:
                raise InvalidInput(
                    f"{name}: unknown value {state!r}; known values: {', '.join(states)}",
                    field=name,
                )


def _check_user_act(act: str, field: str, domain: Domain) -> None:
    if act not in domain.user_act_names:
        known = ", ".join(domain.user_act_names)
        raise InvalidInput(f"{field}: unknown user act {act!r}; known: {known}", field=field)


def csv_cells(stored: Mapping[str, Any] | None) -> list[Any]:
    """One cell per field of ``OBSERVATION_FIELDS`` (a list or a distribution as JSON)."""
    stored = stored or {}
    cells = []
    for name in OBSERVATION_FIELDS:
        value = stored.get(name)
        cells.append(json.dumps(value) if isinstance(value, list | dict) else value)
    return cells


def stored_of_csv(row: Mapping[str, str | None]) -> dict[str, Any]:
    """The stored observation of a CSV row (empty cells are absent fields).

    Raises ``CellError`` when ``attention`` is neither a boolean nor a number.
    """
    stored: dict[str, Any] = {}
    for name in OBSERVATION_FIELDS:
        text = (row.get(name) or "").strip()
        if not text:
            continue
        if name == "attention":
            stored[name] = _attention_cell(text)
        elif text.startswith(("{", "[")):
            stored[name] = json.loads(text)
        else:
            stored[name] = text
    return stored


def _attention_cell(text: str) -> bool | float:
    lowered = text.lower()
    if lowered in _TRUE:
        return True
    if lowered in _FALSE:
        return False
    try:
        return float(text)
    except ValueError as error:
        raise CellError("attention must be true/false or a probability") from error
