"""After a retrain through the API, suggestions appear and dagger/autonomous dialogs run."""

from __future__ import annotations

import itertools
from collections.abc import Iterator

import pytest
from fastapi.testclient import TestClient
from pydantic import TypeAdapter
from tests.fixtures.app import Api, make_settings
from tests.fixtures.database import sqlite_database
from tests.fixtures.seeding import seed_accounts
from tests.integration.helpers import run_dialog

from ozmimic.app import create_app
from ozmimic.bus.events import EVENT_TYPES, LiveEvent
from ozmimic.events.schemas import LiveEventOut

DEMONSTRATIONS = 8


@pytest.fixture(scope="module")
def trained_api(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Api]:
    """One app whose wizard demonstrated a few dialogs and which then retrained (SQLite)."""
    with sqlite_database(tmp_path_factory.mktemp("modes")) as url:
        credentials = seed_accounts(url)
        with TestClient(create_app(make_settings(url))) as client:
            api = Api(client, credentials, url)
            for index in range(DEMONSTRATIONS):
                run_dialog(api.robot, api.wizard, "robot-1", end_at=6 + index % 4)
            yield api


@pytest.fixture(scope="module")
def retrained(trained_api: Api) -> dict[str, object]:
    before = trained_api.wizard.get("/api/v1/models/active").json()["version"]["id"]
    response = trained_api.admin.post("/api/v1/models/retrain", json={"activate": True})
    assert response.status_code == 200, response.text
    version = response.json()["version"]
    if not version["active"]:  # the activation gate may keep a candidate back
        activated = trained_api.admin.post(f"/api/v1/models/{version['id']}/activate")
        assert activated.status_code == 200, activated.text
    return {"before": before, "version": version}


def test_retrain_stores_a_new_active_version_with_a_policy(
    trained_api: Api, retrained: dict[str, object]
) -> None:
    version = retrained["version"]
    assert isinstance(version, dict)
    assert version["id"] != retrained["before"]
    assert version["has_policy"] is True and version["n_dialogs"] == DEMONSTRATIONS
    active = trained_api.wizard.get("/api/v1/models/active").json()
    assert active["version"]["id"] == version["id"]
    assert active["policy"] is not None and "end" in active["policy"]["classes"]
    listed = trained_api.wizard.get("/api/v1/models").json()
    assert [v["id"] for v in listed if v["active"]] == [version["id"]]


def test_suggestions_come_from_the_new_policy(
    trained_api: Api, retrained: dict[str, object]
) -> None:
    dialog = trained_api.robot.post("/api/v1/dialogs", json={"robot": "robot-1"}).json()
    suggestion = dialog["suggestion"]
    assert suggestion is not None
    domain_acts = {
        a["name"] for a in trained_api.wizard.get("/api/v1/domain").json()["system_acts"]
    }
    assert suggestion["action"] in domain_acts
    ranking = suggestion["ranking"]
    assert ranking[0]["action"] == suggestion["action"]
    assert ranking[0]["p"] == pytest.approx(suggestion["confidence"])
    assert all(a["p"] >= b["p"] for a, b in itertools.pairwise(ranking))
    # The wizard demonstrated "present" at turn 1 every time.
    assert suggestion["action"] == "present"


def test_autonomous_dialog_is_decided_by_the_policy(
    trained_api: Api, retrained: dict[str, object]
) -> None:
    dialog = trained_api.robot.post(
        "/api/v1/dialogs", json={"robot": "robot-1", "mode": "autonomous"}
    ).json()
    url = f"/api/v1/dialogs/{dialog['id']}"
    action = trained_api.robot.get(f"{url}/next-action")
    assert action.status_code == 200
    body = action.json()
    assert body["source"] == "policy" and body["action"] == dialog["suggestion"]["action"]
    assert body["confidence"] == pytest.approx(dialog["suggestion"]["confidence"])
    # A wizard's choice on a policy turn is stored as the label only.
    label = trained_api.wizard.post(
        f"{url}/decisions", json={"turn": 1, "action": "offer_more"}
    ).json()
    assert label == {
        "turn": 1,
        "action": body["action"],
        "executed": False,
        "source": "policy",
        "label": "offer_more",
    }
    turn = trained_api.wizard.get(url).json()["turns"][0]
    assert turn["act"] == body["action"] and turn["label"] == "offer_more"


def test_dagger_turns_follow_the_stored_beta_coin(
    trained_api: Api, retrained: dict[str, object]
) -> None:
    dialog_id, _results = run_dialog(
        trained_api.robot, trained_api.wizard, "robot-1", mode="dagger", beta=0.5, end_at=12, seed=3
    )
    turns = trained_api.wizard.get(f"/api/v1/dialogs/{dialog_id}").json()["turns"]
    for turn in turns:
        teacher = turn["beta_coin"] < 0.5
        assert turn["teacher_turn"] is teacher
        assert turn["source"] == ("wizard" if teacher else "policy")
        assert turn["label"] is not None  # the scripted wizard labelled every turn
        if teacher:
            assert turn["act"] == turn["label"]
    assert {t["source"] for t in turns} == {"wizard", "policy"}


def test_every_event_published_is_a_documented_live_event(
    trained_api: Api, retrained: dict[str, object]
) -> None:
    """The stream's messages validate against the models /openapi.json documents (and the
    console's types are generated from): every type, in every mode."""
    bus = trained_api.client.app.state.runtime.bus  # type: ignore[attr-defined]
    published: list[LiveEvent] = []
    bus.add_forwarder(published.append)
    try:
        robot, wizard, admin = trained_api.robot, trained_api.wizard, trained_api.admin
        run_dialog(robot, wizard, "robot-1", mode="dagger", beta=0.5, end_at=5, seed=3)
        dialog = robot.post("/api/v1/dialogs", json={"robot": "robot-1", "mode": "autonomous"})
        url = f"/api/v1/dialogs/{dialog.json()['id']}"
        assert wizard.post(f"{url}/decisions", json={"turn": 1, "action": "end"}).is_success
        assert wizard.put(f"{url}/turns/1/label", json={"label": "present"}).is_success
        review = f"/api/v1/review/dialogs/{dialog.json()['id']}/turns/1"
        assert admin.put(f"{review}/label", json={"label": "offer_more"}).is_success
        assert admin.put(f"{review}/exclusion", json={"excluded": True}).is_success
        assert wizard.patch(url, json={"mode": "wizard"}).is_success
        assert robot.post(f"{url}/end", json={"reason": "test"}).is_success
        version = retrained["version"]
        assert isinstance(version, dict)
        assert admin.post(f"/api/v1/models/{version['id']}/activate").is_success
    finally:
        bus.remove_forwarder(published.append)
    documented = TypeAdapter(LiveEventOut)
    for event in published:
        documented.validate_python(event.to_json())
    # "proposal" (supervised) and "dialog.stale" need a clock: test_supervised.py and
    # test_dialog_lifecycle.py validate them against the same models.
    assert {e.type for e in published} == set(EVENT_TYPES) - {"proposal", "dialog.stale"}
    sources = {e.payload["source"] for e in published if e.type == "decision"}
    assert sources == {"wizard", "policy"}
    (switch,) = [e for e in published if e.type == "mode"]
    assert (switch.turn, switch.payload["mode"], switch.payload["previous_mode"]) == (
        1,
        "wizard",
        "autonomous",
    )
