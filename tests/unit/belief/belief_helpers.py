"""An independent reference for the belief tests: random evidence, λ by definition."""

from __future__ import annotations

import itertools

import numpy as np

from ozmimic.belief import Evidence
from ozmimic.domain import Domain


def _soft(rng: np.random.Generator, states: tuple[str, ...], k: int) -> dict[str, float]:
    chosen = rng.choice(len(states), size=k, replace=False)
    weights = rng.dirichlet(np.ones(k))
    weights[-1] = 1.0 - weights[:-1].sum()
    return {states[i]: float(w) for i, w in zip(chosen, weights, strict=True)}


def random_evidence(rng: np.random.Generator, domain: Domain) -> Evidence:
    """Hard, soft (n-best) or missing values for every evidence field."""
    user_acts = domain.user_act_names
    roll = rng.random()
    user_act: str | dict[str, float] | None
    if roll < 0.2:
        user_act = None
    elif roll < 0.55:
        user_act = user_acts[rng.integers(len(user_acts))]
    else:
        user_act = _soft(rng, user_acts, int(rng.integers(2, 4)))
    roll = rng.random()
    attention = (
        None if roll < 0.3 else bool(rng.random() < 0.5) if roll < 0.5 else float(rng.random())
    )
    fields: dict[str, str | dict[str, float] | None] = {}
    for name in ("o_more", "o_quest"):
        states = domain.variables[name].states
        roll = rng.random()
        fields[name] = (
            None
            if roll < 0.75
            else states[rng.integers(len(states))]
            if roll < 0.85
            else _soft(rng, states, 2)
        )
    return Evidence(user_act=user_act, attention=attention, **fields)  # type: ignore[arg-type]


def reference_likelihood(domain: Domain, evidence: Evidence, act: str) -> dict[tuple, float]:
    """λ(o_more, o_quest, o_att) written out from the definition, with plain loops."""
    v = domain.variables

    def as_dist(value, states):  # type: ignore[no-untyped-def]
        if value is None:
            return None
        if isinstance(value, str):
            return {s: float(s == value) for s in states}
        return {s: float(value.get(s, 0.0)) for s in states}

    att = evidence.attention
    att_dist = (
        None
        if att is None
        else (
            {"false": float(not att), "true": float(att)}
            if isinstance(att, bool)
            else {"false": 1 - att, "true": att}
        )
    )
    nbest = as_dist(evidence.user_act, domain.user_act_names)
    over = {
        "o_more": as_dist(evidence.o_more, v["o_more"].states),
        "o_quest": as_dist(evidence.o_quest, v["o_quest"].states),
    }
    result = {}
    for om, oq, oa in itertools.product(v["o_more"].states, v["o_quest"].states, v["o_att"].states):
        if nbest is None:
            speech = 1.0
        else:
            speech = 0.0
            for user_act, p in nbest.items():
                mapped = domain.observation_for(user_act, act)
                m = mapped.get("o_more", "nothingSaid")
                q = mapped.get("o_quest", "nothingSaid")
                match_m = over["o_more"] is not None or m == om
                match_q = over["o_quest"] is not None or q == oq
                if match_m and match_q:
                    speech += p
        if over["o_more"] is not None:
            speech *= over["o_more"][om]
        if over["o_quest"] is not None:
            speech *= over["o_quest"][oq]
        result[(om, oq, oa)] = speech * (1.0 if att_dist is None else att_dist[oa])
    return result
