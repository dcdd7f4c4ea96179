"""A dialog filtered turn by turn equals pgmpy on the network unrolled over the dialog."""

from __future__ import annotations

import logging

import numpy as np
import pytest
from pgmpy.inference import VariableElimination
from tests.unit.belief.belief_helpers import (
    random_evidence,
    reference_likelihood,
    unrolled_network,
)

from ozmimic.belief import Evidence

logging.getLogger("pgmpy").setLevel(logging.ERROR)


def compare_dialog(museum, model, tracker, acts, evidence, hard_as_pgmpy_evidence=False):
    lambdas = [
        None if hard_as_pgmpy_evidence else reference_likelihood(museum, ev, act)
        for act, ev in zip(acts, evidence, strict=True)
    ]
    net = unrolled_network(museum, model, lambdas)
    engine = VariableElimination(net)
    posteriors = tracker.filter(acts, evidence)
    state = tracker.initial_state()
    hidden = [v.name for v in museum.variables.values() if v.is_hidden]
    queried = hidden + [v.name for v in museum.variables.values() if v.kind == "observation"]
    carried = [v.name for v in tracker.compiled.layout.carried]
    for t in range(1, len(acts) + 1):
        state, _ = tracker.update(state, acts[t - 1], evidence[t - 1])
        given: dict[str, str] = {}
        for s in range(1, t + 1):
            given[f"a_{s}"] = museum.summary_name_of(acts[s - 1])
            if hard_as_pgmpy_evidence:
                ev = evidence[s - 1]
                given.update(
                    {
                        f"o_more_{s}": ev.o_more,
                        f"o_quest_{s}": ev.o_quest,
                        f"o_att_{s}": "true" if ev.attention else "false",
                    }
                )
            else:
                given[f"e_{s}"] = "1"
        names = [f"{n}_{t}" for n in queried if f"{n}_{t}" not in given]
        factors = engine.query(names, evidence=given, joint=False, show_progress=False)
        for name in queried:
            if f"{name}_{t}" in given:
                continue
            f = factors[f"{name}_{t}"]
            expected = [f.get_value(**{f"{name}_{t}": s}) for s in museum.variables[name].states]
            ours = list(posteriors[t].marginals[name].values())
            np.testing.assert_allclose(ours, expected, rtol=0, atol=1e-9, err_msg=f"{name}@{t}")
        joint = engine.query(
            [f"{n}_{t}" for n in carried], evidence=given, joint=True, show_progress=False
        )
        joint.normalize()
        order = [joint.variables.index(f"{n}_{t}") for n in carried]
        np.testing.assert_allclose(
            state.joint, np.transpose(joint.values, order).ravel(), rtol=0, atol=1e-9
        )


@pytest.mark.parametrize("seed", [1, 2, 3])
def test_random_short_dialogs_equal_the_unrolled_network(museum, model, tracker, seed) -> None:
    rng = np.random.default_rng(seed)
    length = 3 if seed < 3 else 4
    acts = [museum.system_act_names[rng.integers(9)] for _ in range(length)]
    evidence = [random_evidence(rng, museum) for _ in range(length)]
    compare_dialog(museum, model, tracker, acts, evidence)


def test_hard_evidence_as_pgmpy_evidence(museum, model, tracker) -> None:
    acts = ["present", "offer_more", "offer_questions", "respond_on-topic"]
    evidence = [
        Evidence(o_more="nothingSaid", o_quest="nothingSaid", attention=True),
        Evidence(o_more="more", o_quest="nothingSaid", attention=False),
        Evidence(o_more="nothingSaid", o_quest="onTopic", attention=True),
        Evidence(o_more="noMore", o_quest="nothingSaid", attention=False),
    ]
    compare_dialog(museum, model, tracker, acts, evidence, hard_as_pgmpy_evidence=True)
