"""The robot/wizard turn loop over HTTP, on SQLite and PostgreSQL."""

from __future__ import annotations

from sqlalchemy import func, select
from tests.fixtures.app import Api
from tests.integration.helpers import error_of, run_dialog, visitor_reply

from ozmimic.db import make_engine, make_sessionmaker
from ozmimic.orm import IdempotencyKey, Turn


def _turn_rows(database_url: str, dialog_id: int) -> list[Turn]:
    engine = make_engine(database_url)
    try:
        with make_sessionmaker(engine)() as session:
            return list(
                session.scalars(select(Turn).where(Turn.dialog_id == dialog_id).order_by(Turn.turn))
            )
    finally:
        engine.dispose()


def test_wizard_dialog_runs_to_its_end_act_and_records_every_turn(api: Api) -> None:
    dialog_id, results = run_dialog(api.robot, api.wizard, "robot-1")
    assert results[-1]["done"] is True
    assert results[-1]["action"]["action"] == "end"
    assert all(r["action"]["source"] == "wizard" for r in results)
    detail = api.wizard.get(f"/api/v1/dialogs/{dialog_id}").json()
    assert detail["status"] == "ended" and detail["end_reason"] == "end_act"
    turns = detail["turns"]
    assert [t["turn"] for t in turns] == list(range(1, len(results) + 1))
    for turn, result in zip(turns, results, strict=True):
        assert turn["act"] == result["action"]["action"] == turn["label"]
        assert turn["decided_by"] == "wizard:wizard-token"
        assert turn["observation"]["user_act"] == visitor_reply(turn["turn"], turn["act"])
        assert turn["belief"] == result["belief"]
        assert turn["decision_latency_ms"] >= 0
        assert turn["decided_at"] is not None and turn["observed_at"] is not None
        assert abs(sum(turn["belief"]["g_more"].values()) - 1.0) < 1e-9
    # No policy yet: suggestions are null, never invented.
    assert all(t["suggestion"] is None for t in turns)


def test_what_a_turn_does_not_have_yet_is_sql_null(api: Api) -> None:
    """An open turn's observation and belief are NULL in the table, not the JSON text 'null'
    (reviews and the retrain window select observed turns in SQL)."""
    opened = api.robot.post("/api/v1/dialogs", json={"robot": "robot-1"}).json()
    api.wizard.post(
        f"/api/v1/dialogs/{opened['id']}/decisions",
        json={"turn": 1, "action": "present", "speech_act": None},
    )
    engine = make_engine(api.database_url)
    try:
        with make_sessionmaker(engine)() as session:
            unobserved = session.scalar(
                select(func.count())
                .select_from(Turn)
                .where(
                    Turn.dialog_id == opened["id"],
                    Turn.observation.is_(None),
                    Turn.belief_state.is_(None),
                    Turn.marginals.is_(None),
                    Turn.speech_act.is_(None),
                )
            )
    finally:
        engine.dispose()
    assert unobserved == 1


def test_next_action_is_204_until_the_wizard_decides(api: Api) -> None:
    dialog = api.robot.post("/api/v1/dialogs", json={"robot": "robot-1"}).json()
    assert dialog["turn"] == 1 and dialog["suggestion"] is None
    assert api.robot.get(f"/api/v1/dialogs/{dialog['id']}/next-action").status_code == 204
    api.wizard.post(
        f"/api/v1/dialogs/{dialog['id']}/decisions",
        json={"turn": 1, "action": "offer_more", "speech_act": "Want to hear more?"},
    )
    action = api.robot.get(f"/api/v1/dialogs/{dialog['id']}/next-action").json()
    assert action == {
        "turn": 1,
        "action": "offer_more",
        "summary_act": 2,
        "speech_act": "Want to hear more?",
        "source": "wizard",
        "confidence": None,
    }


def test_observation_retry_with_same_key_returns_original_and_stores_once(api: Api) -> None:
    dialog = api.robot.post("/api/v1/dialogs", json={"robot": "robot-1"}).json()
    url = f"/api/v1/dialogs/{dialog['id']}"
    api.wizard.post(f"{url}/decisions", json={"turn": 1, "action": "offer_more"})
    body = {"turn": 1, "user_act": [{"act": "affirm", "p": 0.8}, {"act": "negate", "p": 0.2}]}
    headers = {"Idempotency-Key": "robot-1-turn-1"}
    first = api.robot.post(f"{url}/observations", json=body, headers=headers)
    second = api.robot.post(f"{url}/observations", json=body, headers=headers)
    assert first.status_code == second.status_code == 200
    assert first.json() == second.json()
    assert first.json()["next_turn"] == 2
    assert first.json()["pending"] is None  # a wizard dialog has no proposal
    turns = _turn_rows(api.database_url, dialog["id"])
    assert [t.turn for t in turns] == [1, 2]
    engine = make_engine(api.database_url)
    with make_sessionmaker(engine)() as session:
        keys = session.scalar(
            select(func.count())
            .select_from(IdempotencyKey)
            .where(IdempotencyKey.key == "robot-1-turn-1")
        )
    engine.dispose()
    assert keys == 1
    # The same key for a different body is refused, naming the header.
    other = api.robot.post(f"{url}/observations", json={"turn": 2}, headers=headers)
    assert other.status_code == 422
    assert error_of(other)["field"] == "Idempotency-Key"


def test_an_nbest_list_rounded_by_the_robot_is_accepted_and_renormalised(api: Api) -> None:
    """The contract takes a list summing to 1 ± 1e-3 (six-digit rounding included); the
    belief is the one of the same list divided by its sum, not a 500."""
    beliefs = []
    for affirm, negate in ((0.333333, 0.666666), (1 / 3, 2 / 3)):
        dialog = api.robot.post("/api/v1/dialogs", json={"robot": "robot-1"}).json()
        url = f"/api/v1/dialogs/{dialog['id']}"
        api.wizard.post(f"{url}/decisions", json={"turn": 1, "action": "offer_more"})
        body = {
            "turn": 1,
            "user_act": [{"act": "affirm", "p": affirm}, {"act": "negate", "p": negate}],
        }
        answer = api.robot.post(f"{url}/observations", json=body)
        assert answer.status_code == 200, answer.text
        beliefs.append(answer.json()["belief"])
    rounded, exact = beliefs
    for variable, values in exact.items():
        for state, p in values.items():
            assert abs(rounded[variable][state] - p) < 1e-5, (variable, state)


def test_dialog_creation_retry_returns_the_same_dialog(api: Api) -> None:
    headers = {"Idempotency-Key": "open-1"}
    body = {"robot": "robot-1", "exhibit": "Mona Lisa"}
    first = api.robot.post("/api/v1/dialogs", json=body, headers=headers)
    second = api.robot.post("/api/v1/dialogs", json=body, headers=headers)
    assert first.status_code == second.status_code == 201
    assert first.json()["id"] == second.json()["id"]
    listed = api.robot.get("/api/v1/dialogs").json()
    assert [d["id"] for d in listed].count(first.json()["id"]) == 1
    assert len(listed) == 1


def test_observation_for_a_turn_that_is_not_current_is_409_naming_it(api: Api) -> None:
    dialog = api.robot.post("/api/v1/dialogs", json={"robot": "robot-1"}).json()
    url = f"/api/v1/dialogs/{dialog['id']}"
    api.wizard.post(f"{url}/decisions", json={"turn": 1, "action": "present"})
    assert api.robot.post(f"{url}/observations", json={"turn": 1}).status_code == 200
    stale = api.robot.post(f"{url}/observations", json={"turn": 1})
    assert stale.status_code == 409
    body = error_of(stale)
    assert body["current_turn"] == 2 and "current turn is 2" in body["message"]
    early = api.robot.post(f"{url}/observations", json={"turn": 2})
    assert early.status_code == 409 and "not decided" in error_of(early)["message"]
    late = api.wizard.post(f"{url}/decisions", json={"turn": 1, "action": "present"})
    assert late.status_code == 409 and error_of(late)["field"] == "turn"


def test_bad_input_is_422_naming_the_field_and_writes_nothing(api: Api) -> None:
    dialog = api.robot.post("/api/v1/dialogs", json={"robot": "robot-1"}).json()
    url = f"/api/v1/dialogs/{dialog['id']}"
    unknown_act = api.wizard.post(f"{url}/decisions", json={"turn": 1, "action": "dance"})
    assert unknown_act.status_code == 422
    assert error_of(unknown_act)["field"] == "action"
    assert "dance" in unknown_act.json()["message"]
    api.wizard.post(f"{url}/decisions", json={"turn": 1, "action": "present"})
    cases = {
        "user_act": {"turn": 1, "user_act": "juggle"},
        "o_more": {"turn": 1, "o_more": "maybe"},
        "user_act.0.p": {"turn": 1, "user_act": [{"act": "affirm", "p": 1.5}]},
        "attention": {"turn": 1, "attention": "very"},
        "turn": {"turn": "one"},
        "colour": {"turn": 1, "colour": "red"},
    }
    for field, body in cases.items():
        response = api.robot.post(f"{url}/observations", json=body)
        assert response.status_code == 422, (field, response.text)
        assert error_of(response)["field"] == field, (field, response.json())
    not_one = api.robot.post(
        f"{url}/observations",
        json={"turn": 1, "user_act": [{"act": "affirm", "p": 0.5}, {"act": "negate", "p": 0.3}]},
    )
    assert not_one.status_code == 422
    assert error_of(not_one)["field"] == "user_act"
    assert "sum to 0.8" in not_one.json()["message"]
    malformed = api.robot.post(
        f"{url}/observations", content=b"{not json", headers={"Content-Type": "application/json"}
    )
    assert malformed.status_code == 422
    # Nothing was written: turn 1 is still current and unobserved.
    turns = _turn_rows(api.database_url, dialog["id"])
    assert [(t.turn, t.observation) for t in turns] == [(1, None)]


def test_oversized_body_is_413(api: Api) -> None:
    huge = {"robot": "robot-1", "metadata": {"blob": "x" * 100_000}}
    response = api.robot.post("/api/v1/dialogs", json=huge)
    assert response.status_code == 413
    assert response.json()["error"] == "payload_too_large"


def test_autonomous_without_a_trained_policy_is_refused_clearly(api: Api) -> None:
    response = api.robot.post("/api/v1/dialogs", json={"robot": "robot-1", "mode": "autonomous"})
    assert response.status_code == 409
    body = error_of(response)
    assert body["field"] == "mode" and "policy" in body["message"]


def test_dagger_without_policy_falls_back_to_the_wizard_with_a_stored_coin(api: Api) -> None:
    dialog_id, _ = run_dialog(api.robot, api.wizard, "robot-1", mode="dagger", beta=0.3)
    turns = api.wizard.get(f"/api/v1/dialogs/{dialog_id}").json()["turns"]
    assert all(0.0 <= t["beta_coin"] < 1.0 for t in turns)
    assert all(t["teacher_turn"] and t["source"] == "wizard" for t in turns)


def test_end_request_ends_the_dialog_and_later_posts_are_409(api: Api) -> None:
    dialog = api.robot.post("/api/v1/dialogs", json={"robot": "robot-1"}).json()
    url = f"/api/v1/dialogs/{dialog['id']}"
    ended = api.wizard.post(f"{url}/end", json={"reason": "visitor left"})
    assert ended.status_code == 200 and ended.json()["status"] == "ended"
    assert ended.json()["end_reason"] == "visitor left"
    again = api.robot.post(f"{url}/end")
    assert again.status_code == 200 and again.json()["end_reason"] == "visitor left"
    refused = api.wizard.post(f"{url}/decisions", json={"turn": 1, "action": "present"})
    assert refused.status_code == 409


def test_label_of_a_past_turn_can_be_changed_and_is_audited(api: Api) -> None:
    dialog_id, _ = run_dialog(api.robot, api.wizard, "robot-1")
    researcher = api.as_(api.credentials.researcher_token)
    response = researcher.put(
        f"/api/v1/dialogs/{dialog_id}/turns/1/label",
        json={"label": "offer_more", "reason": "should have asked", "excluded": False},
    )
    assert response.status_code == 200
    assert response.json()["label"] == "offer_more"
    assert response.json()["label_by"] == "researcher:researcher-token"
    audit = api.admin.get("/api/v1/audit").json()
    assert any(e["action"] == "label.edit" and e["detail"]["new"] == "offer_more" for e in audit)
    bad = researcher.put(f"/api/v1/dialogs/{dialog_id}/turns/1/label", json={"label": "fly"})
    assert bad.status_code == 422 and error_of(bad)["field"] == "label"
    missing = researcher.put(f"/api/v1/dialogs/{dialog_id}/turns/999/label", json={"label": None})
    assert missing.status_code == 404


def test_domain_endpoint_lists_acts_panel_and_variables(api: Api) -> None:
    domain = api.wizard.get("/api/v1/domain").json()
    assert domain["name"] == "museum" and domain["end_act"] == "end"
    assert len(domain["system_acts"]) == 9
    assert {a["name"] for a in domain["user_acts"]} >= {"affirm", "negate", "silence"}
    variables = {v["name"]: v for v in domain["variables"]}
    assert variables["u_quest"]["states"] == ["nothingSaid", "noQuestion", "onTopic", "offTopic"]
    buttons = [b for group in domain["panel"] for b in group["buttons"]]
    assert {b["act"] for b in buttons} <= {a["name"] for a in domain["system_acts"]}


def test_active_model_is_version_one_in_pgmpy_layout(api: Api) -> None:
    active = api.wizard.get("/api/v1/models/active").json()
    assert active["version"]["id"] == 1 and active["version"]["source"] == "handcrafted"
    assert active["policy"] is None
    cpds = {c["variable"]: c for c in active["cpds"]}
    assert "g_more" in cpds
    for cpd in cpds.values():
        columns = list(zip(*cpd["values"], strict=True))
        assert all(abs(sum(col) - 1.0) < 1e-9 for col in columns)


def test_wizard_switches_mode_for_later_turns(api: Api) -> None:
    dialog = api.robot.post("/api/v1/dialogs", json={"robot": "robot-1"}).json()
    url = f"/api/v1/dialogs/{dialog['id']}"
    refused = api.wizard.request("PATCH", url, json={"mode": "autonomous"})
    assert refused.status_code == 409 and error_of(refused)["field"] == "mode"
    assert api.robot.request("PATCH", url, json={"mode": "dagger"}).status_code == 403
    switched = api.wizard.request("PATCH", url, json={"mode": "dagger", "beta": 0.2})
    assert switched.status_code == 200
    assert (switched.json()["mode"], switched.json()["beta"]) == ("dagger", 0.2)
    api.wizard.post(f"{url}/decisions", json={"turn": 1, "action": "present"})
    api.robot.post(f"{url}/observations", json={"turn": 1})
    turns = api.wizard.get(url).json()["turns"]
    assert turns[0]["beta_coin"] is None  # turn 1 opened in wizard mode
    assert turns[1]["beta_coin"] is not None  # turn 2 opened in dagger mode
    bad = api.wizard.request("PATCH", url, json={"beta": 2})
    assert bad.status_code == 422 and error_of(bad)["field"] == "beta"
