"""Issue 21 (4–6) on both backends: the label queue, the transcript, stale dialogs."""

from __future__ import annotations

import json
import time
from collections.abc import Iterator
from typing import Any

import pytest
from fastapi.testclient import TestClient
from pydantic import TypeAdapter
from sqlalchemy import create_engine, update
from tests.fixtures.app import Api, make_settings
from tests.fixtures.seeding import seed_accounts

from ozmimic.app import create_app
from ozmimic.bus.events import LiveEvent
from ozmimic.dialogs.activity import scan_stale
from ozmimic.events.schemas import LiveEventOut
from ozmimic.orm import Turn

ROBOT = "robot-1"


def _open(api: Api, **extra: Any) -> dict[str, Any]:
    created = api.robot.post("/api/v1/dialogs", json={"robot": ROBOT, **extra})
    assert created.status_code == 201, created.text
    return created.json()  # type: ignore[no-any-return]


def _turn(api: Api, dialog_id: int, turn: int, act: str, **observation: Any) -> dict[str, Any]:
    decided = api.wizard.post(
        f"/api/v1/dialogs/{dialog_id}/decisions", json={"turn": turn, "action": act}
    )
    assert decided.status_code == 200, decided.text
    observed = api.robot.post(
        f"/api/v1/dialogs/{dialog_id}/observations", json={"turn": turn, **observation}
    )
    assert observed.status_code == 200, observed.text
    return observed.json()  # type: ignore[no-any-return]


def _as_policy_turn(database_url: str, dialog_id: int, turn: int) -> None:
    """Make a recorded turn what a dagger β coin or an autonomous dialog leaves: decided by
    the policy, no label (training a policy for that would cost a retrain per backend)."""
    engine = create_engine(database_url)
    try:
        with engine.begin() as connection:
            connection.execute(
                update(Turn)
                .where(Turn.dialog_id == dialog_id, Turn.turn == turn)
                .values(source="policy", decided_by="policy:v1", label=None, label_by=None)
            )
    finally:
        engine.dispose()


def test_the_label_queue_lists_unlabelled_policy_turns_until_labelled(api: Api) -> None:
    dialog = _open(api)
    for turn, act in enumerate(["present", "offer_more", "present"], start=1):
        _turn(api, dialog["id"], turn, act, user_act="affirm", attention=True)
    _as_policy_turn(api.database_url, dialog["id"], 2)
    _as_policy_turn(api.database_url, dialog["id"], 3)

    queue = api.wizard.get("/api/v1/dialogs/unlabeled", params={"dialog_id": dialog["id"]})
    assert queue.status_code == 200, queue.text
    rows = queue.json()
    assert [(r["dialog_id"], r["turn"], r["act"]) for r in rows] == [
        (dialog["id"], 2, "offer_more"),
        (dialog["id"], 3, "present"),
    ]
    # The belief the policy decided from: b_{t-1}, stored with the turn before.
    detail = api.wizard.get(f"/api/v1/dialogs/{dialog['id']}").json()
    assert rows[0]["belief"] == detail["turns"][0]["belief"]
    assert rows[0]["robot"] == ROBOT and rows[0]["dialog_status"] == "open"

    labelled = api.wizard.put(
        f"/api/v1/dialogs/{dialog['id']}/turns/2/label", json={"label": "offer_more"}
    )
    assert labelled.status_code == 200, labelled.text
    left = api.wizard.get("/api/v1/dialogs/unlabeled").json()
    assert [(r["dialog_id"], r["turn"]) for r in left] == [(dialog["id"], 3)]
    # Robots do not label.
    assert api.robot.get("/api/v1/dialogs/unlabeled").status_code == 403


def test_a_transcript_is_stored_returned_exported_and_never_evidence(api: Api) -> None:
    said = "How old is this whale?"
    with_text = _open(api, exhibit="the blue whale")
    without = _open(api)
    heard = {"user_act": [{"act": "ask_on-topic", "p": 0.8}, {"act": "affirm", "p": 0.2}]}
    a = _turn(api, with_text["id"], 1, "present", attention=0.9, transcript=said, **heard)
    b = _turn(api, without["id"], 1, "present", attention=0.9, **heard)
    assert a["belief"] == b["belief"]
    assert a["suggestion"] == b["suggestion"]

    detail = api.wizard.get(f"/api/v1/dialogs/{with_text['id']}").json()
    assert detail["exhibit"] == "the blue whale"
    assert detail["turns"][0]["observation"]["transcript"] == said
    assert (
        "transcript"
        not in api.wizard.get(f"/api/v1/dialogs/{without['id']}").json()["turns"][0]["observation"]
    )

    exported = api.admin.get("/api/v1/review/export/dialogs.jsonl")
    assert exported.status_code == 200, exported.text
    records = [json.loads(line) for line in exported.text.splitlines() if line.strip()]
    record = next(r for r in records if r.get("exhibit") == "the blue whale")
    assert record["turns"][0]["observation"]["transcript"] == said

    too_long = api.robot.post(
        f"/api/v1/dialogs/{with_text['id']}/observations",
        json={"turn": 2, "transcript": "x" * 1001},
    )
    assert too_long.status_code == 422


@pytest.fixture
def stale_api(database_url: str) -> Iterator[Api]:
    """The app with dialogs stale after 1 s of robot silence."""
    credentials = seed_accounts(database_url)
    settings = make_settings(database_url, stale_after_seconds=1.0)
    with TestClient(create_app(settings)) as client:
        yield Api(client, credentials, database_url)


def _listed(api: Api, dialog_id: int) -> dict[str, Any]:
    listing = api.wizard.get("/api/v1/dialogs").json()
    return next(d for d in listing if d["id"] == dialog_id)  # type: ignore[no-any-return]


def test_a_silent_dialog_is_marked_stale_once_and_the_robot_revives_it(stale_api: Api) -> None:
    runtime = stale_api.client.app.state.runtime  # type: ignore[attr-defined]
    events: list[LiveEvent] = []
    runtime.bus.add_forwarder(events.append)
    dialog = _open(stale_api)
    assert _listed(stale_api, dialog["id"])["stale"] is False

    deadline = time.monotonic() + 15
    while not any(e.type == "dialog.stale" for e in events) and time.monotonic() < deadline:
        time.sleep(0.1)
    stale_events = [e for e in events if e.type == "dialog.stale"]
    assert [(e.dialog_id, e.robot) for e in stale_events] == [(dialog["id"], ROBOT)]
    assert stale_events[0].payload["silent_seconds"] >= 1.0
    TypeAdapter(LiveEventOut).validate_python(stale_events[0].to_json())  # documented
    listed = _listed(stale_api, dialog["id"])
    assert listed["stale"] is True and listed["status"] == "open"
    assert scan_stale(runtime) == []  # announced once

    # The robot speaks again: not stale, and announced again only after a new silence.
    _turn(stale_api, dialog["id"], 1, "present", user_act="affirm")
    assert _listed(stale_api, dialog["id"])["stale"] is False

    # Closed from the console: ended with reason "stale", never stale again.
    closed = stale_api.wizard.post(f"/api/v1/dialogs/{dialog['id']}/end", json={"reason": "stale"})
    assert closed.status_code == 200, closed.text
    assert closed.json()["end_reason"] == "stale"
    time.sleep(1.2)
    assert _listed(stale_api, dialog["id"])["stale"] is False
    assert scan_stale(runtime) == []
    runtime.bus.remove_forwarder(events.append)


def test_a_robot_poll_counts_as_activity(stale_api: Api) -> None:
    dialog = _open(stale_api)
    time.sleep(1.2)
    assert _listed(stale_api, dialog["id"])["stale"] is True
    polled = stale_api.robot.get(f"/api/v1/dialogs/{dialog['id']}/next-action")
    assert polled.status_code == 204
    deadline = time.monotonic() + 5  # written by a background thread
    while _listed(stale_api, dialog["id"])["stale"] and time.monotonic() < deadline:
        time.sleep(0.05)
    assert _listed(stale_api, dialog["id"])["stale"] is False
