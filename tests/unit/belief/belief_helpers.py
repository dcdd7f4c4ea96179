"""An independent reference for the belief tests: random evidence, λ by definition."""

from __future__ import annotations

import itertools

import numpy as np
from pgmpy.factors.discrete import TabularCPD
from pgmpy.inference import VariableElimination
from pgmpy.models import DiscreteBayesianNetwork

from ozmimic.belief import DialogModel, Evidence
from ozmimic.domain import PREVIOUS_PREFIX, Domain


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


def unrolled_network(
    domain: Domain, model: DialogModel, lambdas: list[dict[tuple, float] | None]
) -> DiscreteBayesianNetwork:
    """Slices 1..T after a slice 0 holding only the carried variables' initial values."""

    def node(parent: str, t: int) -> str:
        if parent.startswith(PREVIOUS_PREFIX):
            return f"{parent.removeprefix(PREVIOUS_PREFIX)}_{t - 1}"
        return f"{parent}_{t}"

    carried = sorted(
        {
            p.removeprefix(PREVIOUS_PREFIX)
            for v in domain.variables.values()
            for p in v.parents
            if p.startswith(PREVIOUS_PREFIX)
        }
    )
    net = DiscreteBayesianNetwork()
    cpds = []
    for name in carried:
        states = list(domain.variables[name].states)
        net.add_node(f"{name}_0")
        cpds.append(
            TabularCPD(
                f"{name}_0",
                len(states),
                model.initial[name].reshape(-1, 1).tolist(),
                state_names={f"{name}_0": states},
            )
        )
    action = domain.action_variable
    observed = [v for v in domain.variables.values() if v.kind == "observation"]
    for t, lam in enumerate(lambdas, start=1):
        net.add_node(f"a_{t}")
        cpds.append(
            TabularCPD(
                f"a_{t}",
                action.cardinality,
                [[1 / action.cardinality]] * action.cardinality,
                state_names={f"a_{t}": list(action.states)},
            )
        )
        for spec in model.tabular_cpds():
            var = domain.variables[spec["variable"]]
            parents = [node(p, t) for p in var.parents]
            for parent in parents:
                net.add_edge(parent, f"{var.name}_{t}")
            state_names = {f"{var.name}_{t}": list(var.states)}
            for p, n in zip(var.parents, parents, strict=True):
                state_names[n] = list(domain.variables[p.removeprefix(PREVIOUS_PREFIX)].states)
            cpds.append(
                TabularCPD(
                    f"{var.name}_{t}",
                    var.cardinality,
                    spec["values"],
                    evidence=parents,
                    evidence_card=spec["evidence_card"],
                    state_names=state_names,
                )
            )
        if lam is None:
            continue
        obs_nodes = [f"{v.name}_{t}" for v in observed]
        for n in obs_nodes:
            net.add_edge(n, f"e_{t}")
        keys = list(lam)  # itertools.product order == pgmpy column order (last fastest)
        values = np.array([lam[k] for k in keys]) / max(lam.values())
        cpds.append(
            TabularCPD(
                f"e_{t}",
                2,
                [(1 - values).tolist(), values.tolist()],
                evidence=obs_nodes,
                evidence_card=[v.cardinality for v in observed],
                state_names={
                    f"e_{t}": ["0", "1"],
                    **{f"{v.name}_{t}": list(v.states) for v in observed},
                },
            )
        )
    net.add_cpds(*cpds)
    net.check_model()
    return net


def lambdas_from_encoder(tracker, acts, evidence) -> list[dict[tuple, float]]:
    """λ per turn keyed by observation values in domain order (= the layout's order)."""
    observed = [v for v in tracker.domain.variables.values() if v.kind == "observation"]
    assert [v.name for v in observed] == [v.name for v in tracker.compiled.layout.observed]
    keys = list(itertools.product(*(v.states for v in observed)))
    return [
        dict(zip(keys, tracker.encoder.likelihood(ev, act), strict=True))
        for act, ev in zip(acts, evidence, strict=True)
    ]


def smoothed_counts(
    domain: Domain, model: DialogModel, acts: list[str], lambdas: list[dict[tuple, float]]
) -> dict[str, np.ndarray]:
    """Σ_t P(family of each learnable CPD at t | all evidence), by pgmpy on the unrolled net."""
    engine = VariableElimination(unrolled_network(domain, model, lambdas))
    given = {f"a_{t}": domain.summary_name_of(a) for t, a in enumerate(acts, 1)}
    given.update({f"e_{t}": "1" for t in range(1, len(acts) + 1)})
    result = {}
    action = domain.action_variable.name
    for name in model.learnable:
        var = domain.variables[name]
        expected = np.zeros_like(model.cpds[name])
        for t in range(1, len(acts) + 1):
            a = domain.variables[action].states.index(given[f"{action}_{t}"])
            nodes = [
                p.removeprefix(PREVIOUS_PREFIX) + f"_{t - 1}"
                if p.startswith(PREVIOUS_PREFIX)
                else f"{p}_{t}"
                for p in var.parents
                if p != action
            ] + [f"{name}_{t}"]
            factor = engine.query(nodes, evidence=given, joint=True, show_progress=False)
            factor.normalize()
            values = np.transpose(factor.values, [factor.variables.index(n) for n in nodes])
            position = var.parents.index(action)
            index = [slice(None)] * expected.ndim
            index[position] = a
            expected[tuple(index)] += values
        result[name] = expected
    return result
