"""Supervised autonomy on the server (SQLite and PostgreSQL): the policy's act proposed
with a stored deadline, a wizard's override or hold before it, the commit at the deadline
reaching the robot's long-poll; provenance and mode per turn; a mode switch acting on the
waiting turn."""

from __future__ import annotations

import csv
import io
import json
import threading
import time
from collections.abc import Iterator
from dataclasses import dataclass
from datetime import datetime
from pathlib import Path
from typing import Any

import httpx
import pytest
from fastapi.testclient import TestClient
from pydantic import TypeAdapter
from tests.fixtures.app import Api, make_settings
from tests.fixtures.database import BACKENDS, fresh_database
from tests.fixtures.seeding import seed_accounts
from tests.fixtures.supervised import deadline_of
from tests.integration.retrain_helpers import record_dialogs, simulated_dialogs

from ozmimic.app import create_app
from ozmimic.domain.loader import DOMAINS_DIR
from ozmimic.events.schemas import LiveEventOut

COUNTDOWN = 1.5  # the default countdown of these apps (s)
DIALOGS = "/api/v1/dialogs"
REVIEW = "/api/v1/review"


@dataclass
class Trained:
    api: Api
    url: str
    directory: Path


def _retrain(api: Api) -> None:
    response = api.admin.post("/api/v1/models/retrain", json={"activate": True})
    assert response.status_code == 200, response.text
    version = response.json()["version"]
    if not version["active"]:  # the activation gate may keep a candidate back
        activated = api.admin.post(f"/api/v1/models/{version['id']}/activate")
        assert activated.status_code == 200, activated.text
    assert version["has_policy"] is True


@pytest.fixture(scope="module", params=BACKENDS)
def trained(
    request: pytest.FixtureRequest, tmp_path_factory: pytest.TempPathFactory
) -> Iterator[Trained]:
    """An app whose active version has a learned policy, per backend."""
    directory = tmp_path_factory.mktemp("supervised")
    with fresh_database(str(request.param), directory) as url:
        credentials = seed_accounts(url)
        settings = make_settings(url, supervised_countdown_seconds=COUNTDOWN)
        with TestClient(create_app(settings)) as client:
            api = Api(client, credentials, url)
            record_dialogs(url, simulated_dialogs(12, seed=3))  # after the app's first version
            _retrain(api)
            yield Trained(api, url, directory)


def _open(api: Api, mode: str = "supervised") -> dict[str, Any]:
    created = api.robot.post(DIALOGS, json={"robot": "robot-1", "mode": mode})
    assert created.status_code == 201, created.text
    body: dict[str, Any] = created.json()
    return body


def _detail(api: Api, dialog_id: int) -> dict[str, Any]:
    response = api.wizard.get(f"{DIALOGS}/{dialog_id}")
    assert response.status_code == 200, response.text
    body: dict[str, Any] = response.json()
    return body


def test_a_proposal_is_shown_with_its_deadline_and_announced(trained: Trained) -> None:
    api = trained.api
    before = time.time()
    dialog = _open(api)
    pending = dialog["pending"]
    assert pending["turn"] == 1 and pending["action"] == dialog["suggestion"]["action"]
    assert pending["confidence"] == pytest.approx(dialog["suggestion"]["confidence"])
    assert pending["waiting_for"] == "deadline" and pending["held"] is False
    assert pending["deadline"].endswith(("+00:00", "Z"))  # RFC 3339, with its zone
    assert before + COUNTDOWN - 0.5 < deadline_of(pending) < time.time() + COUNTDOWN + 0.5
    shown = _detail(api, dialog["id"])["pending"]
    assert shown is not None and deadline_of(shown) == pytest.approx(deadline_of(pending))
    bus = api.client.app.state.runtime.bus  # type: ignore[attr-defined]
    proposals = [e for e in list(bus._buffer) if e.type == "proposal"]
    assert any(e.dialog_id == dialog["id"] and e.turn == 1 for e in proposals)
    documented = TypeAdapter(LiveEventOut)  # the stream's documented, typed events
    for event in proposals:
        documented.validate_python(event.to_json())
    api.robot.post(f"{DIALOGS}/{dialog['id']}/end", json={})


def test_at_the_deadline_the_proposal_reaches_the_robots_long_poll(trained: Trained) -> None:
    api = trained.api
    dialog = _open(api)
    deadline = deadline_of(dialog["pending"])
    polled = api.robot.get(f"{DIALOGS}/{dialog['id']}/next-action", params={"wait": 10})
    arrived = time.time()
    assert polled.status_code == 200, polled.text
    act = polled.json()
    assert act["source"] == "policy" and act["action"] == dialog["pending"]["action"]
    assert deadline - 0.01 <= arrived < deadline + 1.0  # never early, soon after
    turn = _detail(api, dialog["id"])["turns"][0]
    assert turn["provenance"] == "deadline" and turn["mode"] == "supervised"
    assert turn["label"] is None  # a countdown is not the wizard's label
    assert turn["decided_by"].startswith("policy")
    assert _detail(api, dialog["id"])["pending"] is None
    # The observation's answer tells the robot the next proposal and its deadline.
    observed = api.robot.post(
        f"{DIALOGS}/{dialog['id']}/observations",
        json={"turn": 1, "user_act": "affirm"},
        headers={"Idempotency-Key": f"deadline-{dialog['id']}-1"},
    )
    assert observed.status_code == 200, observed.text
    answer = observed.json()
    assert answer["pending"] is not None and answer["pending"]["turn"] == 2
    assert answer["pending"] == _detail(api, dialog["id"])["pending"]
    api.robot.post(f"{DIALOGS}/{dialog['id']}/end", json={})


def test_proposals_due_together_each_commit_once_at_their_deadlines(trained: Trained) -> None:
    """Deadlines that cluster (robots that started together) are committed in one pass of
    the worker: every one reaches its robot, none early, each turn decided once."""
    api = trained.api
    dialogs = [_open(api) for _ in range(5)]
    for dialog in dialogs:
        polled = api.robot.get(f"{DIALOGS}/{dialog['id']}/next-action", params={"wait": 10})
        assert polled.status_code == 200, polled.text
        assert polled.json()["action"] == dialog["pending"]["action"]
    for dialog in dialogs:
        turn = _detail(api, dialog["id"])["turns"][0]
        assert turn["provenance"] == "deadline"
        decided_at = datetime.fromisoformat(turn["decided_at"]).timestamp()
        assert decided_at >= deadline_of(dialog["pending"])  # never early
        api.robot.post(f"{DIALOGS}/{dialog['id']}/end", json={})


def _other_act(api: Api, act: str) -> str:
    names = [a["name"] for a in api.wizard.get("/api/v1/domain").json()["system_acts"]]
    return next(n for n in names if n not in (act, "end"))


def test_a_wizards_decision_before_the_deadline_replaces_the_proposal(trained: Trained) -> None:
    api = trained.api
    dialog = _open(api)
    proposed = dialog["pending"]["action"]
    other = _other_act(api, proposed)
    url = f"{DIALOGS}/{dialog['id']}"
    decided = api.wizard.post(
        f"{url}/decisions", json={"turn": 1, "action": other, "reason": "visitor left"}
    )
    assert decided.status_code == 200, decided.text
    assert decided.json()["executed"] is True
    assert api.robot.get(f"{url}/next-action").json()["action"] == other
    time.sleep(COUNTDOWN + 0.5)  # past the deadline: nothing more happens
    turn = _detail(api, dialog["id"])["turns"][0]
    assert turn["act"] == other and turn["source"] == "wizard"
    assert turn["provenance"] == "wizard" and turn["label"] == other
    assert turn["label_reason"] == "visitor left" and turn["suggestion"]["action"] == proposed
    api.robot.post(f"{url}/end", json={})


def test_an_explicit_accept_is_a_label_with_provenance_accept(trained: Trained) -> None:
    api = trained.api
    dialog = _open(api)
    url = f"{DIALOGS}/{dialog['id']}"
    proposed = dialog["pending"]["action"]
    decided = api.wizard.post(
        f"{url}/decisions", json={"turn": 1, "action": proposed, "accept": True}
    )
    assert decided.status_code == 200 and decided.json()["executed"] is True
    turn = _detail(api, dialog["id"])["turns"][0]
    assert turn["provenance"] == "accept" and turn["label"] == proposed
    assert turn["source"] == "wizard" and turn["mode"] == "supervised"
    api.robot.post(f"{url}/end", json={})


def test_a_hold_stops_the_clock_until_a_decision(trained: Trained) -> None:
    api = trained.api
    dialog = _open(api)
    url = f"{DIALOGS}/{dialog['id']}"
    held = api.wizard.post(f"{url}/hold", json={"turn": 1})
    assert held.status_code == 200, held.text
    assert held.json()["pending"]["held"] is True
    assert held.json()["pending"]["waiting_for"] == "wizard"
    assert held.json()["pending"]["deadline"] is None  # no clock runs while held
    assert api.robot.post(f"{url}/hold", json={"turn": 1}).status_code == 403
    time.sleep(COUNTDOWN + 0.5)
    assert api.robot.get(f"{url}/next-action").status_code == 204  # the deadline passed
    assert _detail(api, dialog["id"])["pending"]["held"] is True
    proposed = dialog["pending"]["action"]
    decided = api.wizard.post(f"{url}/decisions", json={"turn": 1, "action": proposed})
    assert decided.status_code == 200 and decided.json()["executed"] is True
    assert api.robot.get(f"{url}/next-action").json()["source"] == "wizard"
    assert api.wizard.post(f"{url}/hold", json={"turn": 1}).status_code == 409
    api.robot.post(f"{url}/end", json={})


def test_a_confirm_act_waits_for_the_wizard(trained: Trained) -> None:
    """A domain in which `present` (the policy's first act) needs a confirmation."""
    text = (DOMAINS_DIR / "museum.toml").read_text(encoding="utf-8")
    marker = '[[system_acts]]\nname = "present"\n'
    assert marker in text
    confirming = trained.directory / "museum-confirm.toml"
    confirming.write_text(text.replace(marker, marker + 'supervised = "confirm"\n'), "utf-8")
    settings = make_settings(trained.url, domain=str(confirming), supervised_countdown_seconds=0.2)
    with TestClient(create_app(settings)) as client:
        api = Api(client, trained.api.credentials, trained.url)
        dialog = _open(api)
        pending = dialog["pending"]
        assert pending["action"] == "present"
        assert pending["waiting_for"] == "confirmation" and pending["deadline"] is None
        url = f"{DIALOGS}/{dialog['id']}"
        time.sleep(0.6)
        assert api.robot.get(f"{url}/next-action").status_code == 204
        confirmed = api.wizard.post(
            f"{url}/decisions", json={"turn": 1, "action": "present", "provenance": "accept"}
        )
        assert confirmed.status_code == 200, confirmed.text
        assert _detail(api, dialog["id"])["turns"][0]["provenance"] == "accept"
        assert api.robot.get(f"{url}/next-action").json()["action"] == "present"
        api.robot.post(f"{url}/end", json={})


def test_without_a_policy_a_supervised_dialog_waits_for_the_wizard(api: Api) -> None:
    dialog = _open(api)
    pending = dialog["pending"]
    assert pending == {
        "turn": 1,
        "action": None,
        "confidence": None,
        "deadline": None,
        "held": False,
        "waiting_for": "wizard",
    }
    url = f"{DIALOGS}/{dialog['id']}"
    assert _detail(api, dialog["id"])["pending"]["waiting_for"] == "wizard"
    assert api.robot.get(f"{url}/next-action", params={"wait": 0.3}).status_code == 204
    decided = api.wizard.post(f"{url}/decisions", json={"turn": 1, "action": "present"})
    assert decided.status_code == 200 and decided.json()["executed"] is True
    turn = _detail(api, dialog["id"])["turns"][0]
    assert turn["mode"] == "supervised" and turn["provenance"] == "wizard"
    # PATCH to supervised without a policy is allowed too: it still waits for the wizard.
    other = _open(api, mode="wizard")
    switched = api.wizard.request("PATCH", f"{DIALOGS}/{other['id']}", json={"mode": "supervised"})
    assert switched.status_code == 200 and switched.json()["pending"]["waiting_for"] == "wizard"


def _poll_in_thread(api: Api, url: str, results: list[httpx.Response]) -> threading.Thread:
    thread = threading.Thread(
        target=lambda: results.append(api.robot.get(f"{url}/next-action", params={"wait": 10}))
    )
    thread.start()
    return thread


def test_switching_to_autonomous_unblocks_the_waiting_long_poll(trained: Trained) -> None:
    api = trained.api
    dialog = _open(api, mode="wizard")
    url = f"{DIALOGS}/{dialog['id']}"
    results: list[httpx.Response] = []
    thread = _poll_in_thread(api, url, results)
    time.sleep(0.3)  # the robot is parked on its long-poll
    started = time.monotonic()
    switched = api.wizard.request("PATCH", url, json={"mode": "autonomous"})
    assert switched.status_code == 200 and switched.json()["mode"] == "autonomous"
    thread.join(10)
    assert results and results[0].status_code == 200, results
    assert results[0].json()["source"] == "policy"
    assert time.monotonic() - started < 2.0
    listed = api.wizard.get(DIALOGS, params={"robot": "robot-1", "status": "open"}).json()
    assert next(d for d in listed if d["id"] == dialog["id"])["mode"] == "autonomous"
    turn = _detail(api, dialog["id"])["turns"][0]
    assert turn["mode"] == "autonomous" and turn["provenance"] == "policy"
    assert turn["label"] is None
    api.robot.post(f"{url}/end", json={})


def test_switching_to_supervised_proposes_for_the_waiting_turn(trained: Trained) -> None:
    api = trained.api
    dialog = _open(api, mode="wizard")
    url = f"{DIALOGS}/{dialog['id']}"
    switched = api.wizard.request("PATCH", url, json={"mode": "supervised"})
    assert switched.status_code == 200, switched.text
    pending = switched.json()["pending"]
    assert pending["waiting_for"] == "deadline" and pending["turn"] == 1
    polled = api.robot.get(f"{url}/next-action", params={"wait": 10})
    assert polled.status_code == 200 and polled.json()["source"] == "policy"
    assert time.time() >= deadline_of(pending) - 0.01
    # Back to wizard: the next turn waits for the wizard; each turn keeps its mode.
    observed = api.robot.post(
        f"{url}/observations",
        json={"turn": 1, "user_act": "affirm"},
        headers={"Idempotency-Key": f"sup-{dialog['id']}-1"},
    )
    assert observed.status_code == 200, observed.text
    assert api.wizard.request("PATCH", url, json={"mode": "wizard"}).json()["pending"] is None
    api.wizard.post(f"{url}/decisions", json={"turn": 2, "action": "offer_more"})
    turns = _detail(api, dialog["id"])["turns"]
    assert [(t["mode"], t["provenance"]) for t in turns] == [
        ("supervised", "deadline"),
        ("wizard", "wizard"),
    ]
    api.robot.post(f"{url}/end", json={})


def test_exports_carry_mode_and_provenance_per_turn(trained: Trained) -> None:
    api = trained.api
    dialog = _open(api)
    url = f"{DIALOGS}/{dialog['id']}"
    assert api.robot.get(f"{url}/next-action", params={"wait": 10}).status_code == 200
    api.robot.post(f"{url}/end", json={})
    researcher = api.admin
    exported = researcher.get(f"{REVIEW}/export/dialogs.jsonl")
    assert exported.status_code == 200, exported.text
    records = [json.loads(line) for line in exported.text.splitlines() if line.strip()]
    record = next(
        r
        for r in records
        if r["turns"]
        and r.get("robot") == "robot-1"
        and r["turns"][0].get("provenance") == "deadline"
    )
    assert record["turns"][0]["mode"] == "supervised"
    table = researcher.get(f"{REVIEW}/export/turns.csv", params={"robot": "robot-1"})
    assert table.status_code == 200, table.text
    rows = [
        r for r in csv.DictReader(io.StringIO(table.text)) if int(r["dialog_id"]) == dialog["id"]
    ]
    assert rows and rows[0]["provenance"] == "deadline" and rows[0]["mode"] == "supervised"
    assert rows[0]["label"] == ""
