"""The shipped museum domain matches the paper's Tables 1 and 2 and Fig. 3."""

import numpy as np
import pytest

from ozmimic.domain import available_domains, load_domain


@pytest.fixture(scope="module")
def museum():
    return load_domain("museum")


def test_museum_is_shipped() -> None:
    assert "museum" in available_domains()


def test_system_acts_follow_table_1(museum) -> None:
    assert museum.system_act_names == (
        "present",
        "resume_present",
        "offer_more",
        "offer_questions",
        "respond_on-topic",
        "respond_off-topic",
        "refuse_answer",
        "ask_repeat",
        "end",
    )
    summaries = [museum.summary_of(name) for name in museum.system_act_names]
    assert summaries == [1, 1, 2, 3, 4, 4, 4, 5, 6]
    assert museum.system_act("respond_off-topic").action_class == "4.2"
    assert museum.summary_name_of("refuse_answer") == "respond"
    assert museum.end_act == "end"
    shortcuts = [act.shortcut for act in museum.system_acts]
    assert len(set(shortcuts)) == len(shortcuts) and all(len(s) == 1 for s in shortcuts)


def test_user_acts_follow_table_2(museum) -> None:
    assert set(museum.user_act_names) == {
        "affirm",
        "negate",
        "request_more",
        "request_stop",
        "ask_on-topic",
        "ask_off-topic",
        "silence",
    }


def test_observation_mapping_depends_on_the_executed_act(museum) -> None:
    assert museum.observation_for("negate", "offer_more") == {"o_more": "noMore"}
    assert museum.observation_for("negate", "offer_questions") == {"o_quest": "noQuestion"}
    assert museum.observation_for("negate", "present") == {}
    assert museum.observation_for("affirm", "offer_more") == {"o_more": "more"}
    assert museum.observation_for("ask_off-topic", None) == {"o_quest": "offTopic"}
    assert museum.observation_for("silence", "offer_more") == {}
    with pytest.raises(KeyError, match="unknown user act"):
        museum.observation_for("shout", "present")


def test_variables_follow_the_contract(museum) -> None:
    v = museum.variables
    assert v["a"].states == museum.summary_act_names and len(v["a"].states) == 6
    assert v["g_more"].states == v["g_quest"].states == v["o_att"].states == ("false", "true")
    assert (
        v["u_more"].states
        == v["h_more"].states
        == v["o_more"].states
        == ("nothingSaid", "more", "noMore")
    )
    assert (
        v["u_quest"].states
        == v["h_quest"].states
        == v["o_quest"].states
        == ("nothingSaid", "noQuestion", "onTopic", "offTopic")
    )
    assert v["g_more"].parents == ("a", "prev.g_more")
    assert v["u_quest"].parents == ("a", "g_quest")
    assert v["h_quest"].parents == ("u_quest", "prev.h_quest")
    assert v["o_att"].parents == ("g_more",)
    learnable = {name for name, var in v.items() if var.learnable}
    assert learnable == {"g_more", "g_quest", "u_more", "u_quest"}
    assert museum.speech_observations == ("o_more", "o_quest")


def test_every_cpd_row_is_a_distribution(museum) -> None:
    for var in museum.variables.values():
        if var.cpd is None:
            continue
        assert var.cpd.shape[-1] == var.cardinality
        np.testing.assert_allclose(var.cpd.sum(axis=-1), 1.0, atol=1e-12)
        assert np.all(var.cpd >= 0)


def test_history_keeps_the_last_value_said(museum) -> None:
    h = museum.variables["h_quest"]
    states = h.states
    for said in states:
        for previous in states:
            expected = previous if said == "nothingSaid" else said
            row = h.cpd[states.index(said), states.index(previous)]
            assert row[states.index(expected)] == 1.0 and row.sum() == 1.0


def test_hand_crafted_parameters_say_what_the_paper_says(museum) -> None:
    g_more, g_quest = museum.variables["g_more"].cpd, museum.variables["g_quest"].cpd
    present, respond = 0, 3
    # presenting can bore the user and can raise a question
    assert 0 < g_more[present, 1, 0] < 0.2
    assert 0 < g_quest[present, 0, 1] < 0.3
    # answering tends to satisfy the question goal
    assert g_quest[respond, 1, 0] > 0.5
    u_more = museum.variables["u_more"].cpd
    offer_more = 1
    assert u_more[offer_more, 1, 1] > 0.7 and u_more[offer_more, 0, 2] > 0.7
    o_more = museum.variables["o_more"].cpd
    assert np.all((np.diag(o_more) >= 0.85) & (np.diag(o_more) <= 0.9))
    o_att = museum.variables["o_att"].cpd
    assert o_att[1, 1] == pytest.approx(0.8) and o_att[0, 1] == pytest.approx(0.3)


def test_panel_has_a_button_for_every_act(museum) -> None:
    buttons = [b for group in museum.panel for b in group.buttons]
    assert {b.act for b in buttons} == set(museum.system_act_names)
    assert len(buttons) > len(museum.system_act_names)  # several texts per act
    keys = [b.shortcut for b in buttons if b.shortcut]
    assert len(keys) == len(set(keys))
    for b in buttons:
        if b.shortcut:
            assert b.shortcut == museum.system_act(b.act).shortcut


def test_load_by_path_equals_load_by_name(museum) -> None:
    from ozmimic.domain.loader import DOMAINS_DIR

    other = load_domain(DOMAINS_DIR / "museum.toml")
    assert other.system_acts == museum.system_acts
    for name, var in museum.variables.items():
        assert np.array_equal(var.cpd, other.variables[name].cpd) or var.cpd is None


def test_ending_needs_a_wizard_and_refusing_a_longer_look_in_supervised_mode(museum) -> None:
    acts = {a.name: a for a in museum.system_acts}
    assert acts["end"].supervised == "confirm"
    assert acts["refuse_answer"].supervised == "countdown"
    assert acts["refuse_answer"].countdown_seconds == 6.0
    assert acts["present"].countdown_seconds is None  # the server's default
