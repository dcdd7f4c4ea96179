"""θ as a value object: exact JSON round trip, pgmpy layout, two-slice network, BIF."""

from __future__ import annotations

import json
import logging

import numpy as np
import pytest
from pgmpy.factors.discrete import TabularCPD
from pgmpy.inference import VariableElimination
from pgmpy.readwrite import BIFReader

from ozmimic.belief import DialogModel
from ozmimic.domain import load_domain

logging.getLogger("pgmpy").setLevel(logging.ERROR)


def test_round_trip_through_json_is_exact(museum, model) -> None:
    rng = np.random.default_rng(0)
    learned = model.with_cpds(
        {
            name: rng.dirichlet(
                np.ones(model.cpds[name].shape[-1]), size=model.cpds[name].shape[:-1]
            )
            for name in model.learnable
        }
    )
    restored = DialogModel.from_dict(json.loads(json.dumps(learned.to_dict())), museum)
    assert restored == learned and restored != model
    for name in learned.cpds:
        assert restored.cpds[name].tobytes() == learned.cpds[name].tobytes()


def test_from_dict_refuses_other_domains_and_bad_rows(museum, model) -> None:
    data = model.to_dict()
    with pytest.raises(ValueError, match="domain"):
        DialogModel.from_dict({**data, "domain": "zoo"}, museum)
    broken = json.loads(json.dumps(data))
    broken["cpds"]["g_more"][0][0] = [0.5, 0.6]
    with pytest.raises(ValueError, match=r"'g_more'.*not 1"):
        DialogModel.from_dict(broken, museum)


def test_model_is_immutable(model) -> None:
    with pytest.raises(ValueError):
        model.cpds["g_more"][0, 0, 0] = 0.5


def test_learnable_and_clamped(model) -> None:
    assert set(model.learnable) == {"g_more", "g_quest", "u_more", "u_quest"}
    assert set(model.clamped) == {"h_more", "h_quest", "o_more", "o_quest", "o_att"}


def test_tabular_cpds_build_pgmpy_cpds(model) -> None:
    specs = {s["variable"]: s for s in model.tabular_cpds()}
    g = specs["g_more"]
    assert g["parents"] == ["a", "g_more_prev"] and g["evidence_card"] == [6, 2]
    cpd = TabularCPD(
        g["variable"],
        g["variable_card"],
        g["values"],
        evidence=g["parents"],
        evidence_card=g["evidence_card"],
        state_names=g["state_names"],
    )
    # P(g_more = false | a = present, g_more_prev = true) is the boredom probability
    value = cpd.get_value(g_more="false", a="present", g_more_prev="true")
    assert value == model.cpds["g_more"][0, 1, 0]
    for spec in specs.values():
        np.testing.assert_allclose(np.sum(spec["values"], axis=0), 1.0, atol=1e-12)


def test_two_slice_network_passes_check_model(model) -> None:
    net = model.to_pgmpy()
    assert net.check_model()
    assert {"g_more_prev", "h_quest_prev", "a", "o_att"} <= set(net.nodes())
    assert ("u_quest", "h_quest") in net.edges() and ("h_quest_prev", "h_quest") in net.edges()


@pytest.mark.slow
def test_bif_is_read_back_by_pgmpy(tmp_path, model) -> None:
    path = tmp_path / "museum.bif"
    model.write_bif(path)
    read = BIFReader(str(path)).get_model()
    assert read.check_model()
    original = VariableElimination(model.to_pgmpy())
    again = VariableElimination(read)
    evidence = {"a": "offer_more", "o_more": "more", "o_att": "true"}
    for var in ("g_more", "g_quest", "h_more"):
        p = original.query([var], evidence=evidence, show_progress=False)
        q = again.query([var], evidence=evidence, show_progress=False)
        for state in load_domain("museum").variables[var].states:
            assert q.get_value(**{var: state}) == pytest.approx(
                p.get_value(**{var: state}), abs=1e-9
            )
