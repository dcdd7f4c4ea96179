"""Issue 21 items 4–6 in Chromium: the "to label" queue, the context, the dialog lifecycle."""

from __future__ import annotations

import time
import uuid
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest
from playwright.sync_api import Page, expect
from tests.e2e.conftest import admin_of, log_in, open_console, robot_of, wizard_of
from tests.e2e.demo_server import demo_server
from tests.e2e.helpers import Rest
from tests.fixtures.database import fresh_database
from tests.fixtures.live_server import LiveServer
from tests.fixtures.seeding import seed_accounts

STALE_AFTER_SECONDS = 4


@pytest.fixture(scope="module")
def server(tmp_path_factory: pytest.TempPathFactory) -> Iterator[LiveServer]:
    """This module's server: dialogs are stale after a few seconds of robot silence."""
    directory = tmp_path_factory.mktemp("lifecycle-server")
    with fresh_database("sqlite", directory) as url:
        live = LiveServer(
            url,
            seed_accounts(url),
            directory / "server.log",
            extra_env={"OZMIMIC_STALE_AFTER_SECONDS": str(STALE_AFTER_SECONDS)},
        )
        live.start()
        try:
            yield live
        finally:
            live.stop()


def _retrain(server: LiveServer) -> dict[str, Any]:
    admin = admin_of(server)
    admin.timeout = 300
    version: dict[str, Any] = admin.ok("POST", "/api/v1/models/retrain", json={})["version"]
    return version


def test_a_policy_turn_labelled_from_the_queue_reaches_the_next_retrain(
    page: Page, trained: LiveServer
) -> None:
    robot, wizard = robot_of(trained), wizard_of(trained)
    # The last retrain's training data (the fixture's), whether or not it was activated.
    before = max(wizard.ok("GET", "/api/v1/models"), key=lambda v: v["id"])
    dialog = robot.open_dialog(mode="autonomous")
    while dialog["id"] % 5 == 0:  # a held-out dialog would evaluate, not train
        robot.ok("POST", f"/api/v1/dialogs/{dialog['id']}/end", json={})
        dialog = robot.open_dialog(mode="autonomous")
    # The robot goes on without anyone: two policy turns, the third one decided.
    for turn in (1, 2):
        action = robot.next_action(dialog["id"], wait=5)
        assert action is not None and action["source"] == "policy", action
        robot.observe(dialog["id"], turn, user_act="silence", attention=True)
    queued = wizard.ok("GET", "/api/v1/dialogs/unlabeled", params={"dialog_id": dialog["id"]})
    acts = {row["turn"]: row["act"] for row in queued}
    assert sorted(acts) == [1, 2, 3]

    open_console(page, trained, dialog["id"])
    queue = page.locator("[data-label-queue]")
    expect(queue.locator("[data-queue-item]")).to_have_count(3)
    # Enter agrees with the policy's act; an act's key labels with that act.
    queue.locator("[data-turn='1']").click()
    page.keyboard.press("Enter")
    expect(queue.locator("[data-queue-item]")).to_have_count(2)
    other = "ask_repeat" if acts[2] != "ask_repeat" else "present"
    key = page.locator(f".act-button[data-act='{other}'] kbd").first.inner_text()
    expect(page.locator("[data-queue-item]:focus")).to_have_attribute("data-turn", "2")
    page.keyboard.press(key)
    expect(queue.locator("[data-queue-item]")).to_have_count(1)
    # Labelling the queue decided nothing: the current turn is still the policy's.
    turns = wizard.ok("GET", f"/api/v1/dialogs/{dialog['id']}")["turns"]
    assert [(t["turn"], t["source"], t["label"]) for t in turns[:2]] == [
        (1, "policy", acts[1]),
        (2, "policy", other),
    ]
    assert turns[2]["label"] is None

    # The end-dialog control: the robot's next poll hears that the dialog has ended.
    page.get_by_role("button", name="End dialog").click()
    expect(page.locator("[data-testid=turn]")).to_contain_text("ended")
    ended = wizard.ok("GET", f"/api/v1/dialogs/{dialog['id']}")
    assert ended["status"] == "ended" and ended["end_reason"] in ("wizard", "stale")
    poll = robot.request("GET", f"/api/v1/dialogs/{dialog['id']}/next-action")
    assert poll.status_code == 409, poll.text

    version = _retrain(trained)
    assert dialog["id"] in version["metrics"]["train_dialog_ids"]
    # Exactly the two labels joined the training data (the third turn has none).
    assert version["metrics"]["n_examples"] == before["metrics"]["n_examples"] + 2


def test_the_transcript_the_exhibit_and_the_said_sentences_are_shown(
    page: Page, server: LiveServer
) -> None:
    robot, wizard = robot_of(server), wizard_of(server)
    domain = wizard.ok("GET", "/api/v1/domain")
    presents = [b for g in domain["panel"] for b in g["buttons"] if b["act"] == "present"]
    dialog = robot.open_dialog(exhibit="the blue whale skeleton")
    wizard.ok(
        "POST",
        f"/api/v1/dialogs/{dialog['id']}/decisions",
        json={"turn": 1, "action": "present", "speech_act": presents[0]["id"]},
        headers={"Idempotency-Key": str(uuid.uuid4())},
    )
    robot.observe(
        dialog["id"], 1, user_act="ask_on-topic", attention=True, transcript="How old is it?"
    )
    open_console(page, server, dialog["id"])
    expect(page.locator("[data-testid=exhibit]")).to_contain_text("the blue whale skeleton")
    expect(page.locator("[data-testid=transcript]")).to_contain_text("How old is it?")
    said = page.locator(f".act-button[data-button='{presents[0]['id']}']")
    expect(said).to_have_attribute("data-said", "")
    if len(presents) > 1:
        unsaid = page.locator(f".act-button[data-button='{presents[1]['id']}']")
        expect(unsaid).not_to_have_attribute("data-said", "")


def test_a_silent_robot_s_dialog_gets_a_stale_badge_and_can_be_closed(
    page: Page, server: LiveServer
) -> None:
    robot, wizard = robot_of(server), wizard_of(server)
    log_in(page, server.url, server.wizard_username, server.wizard_password)
    dialog = robot.open_dialog()
    entry = page.locator(f".dialog-list li:has(> [data-dialog='{dialog['id']}'])")
    expect(entry).to_be_visible()
    # The scan announces it (dialog.stale) and the list shows the badge.
    expect(entry.locator(".stale-badge")).to_be_visible(timeout=STALE_AFTER_SECONDS * 1000 + 15_000)
    page.locator(f".dialog-list [data-dialog='{dialog['id']}']").click()
    expect(page.locator("[data-testid=stale]")).to_be_visible()
    entry.get_by_role("button", name="close").click()
    expect(entry).to_have_count(0)
    deadline = time.monotonic() + 10
    while wizard.ok("GET", f"/api/v1/dialogs/{dialog['id']}")["status"] != "ended":
        assert time.monotonic() < deadline
        time.sleep(0.1)
    assert wizard.ok("GET", f"/api/v1/dialogs/{dialog['id']}")["end_reason"] == "stale"


def test_stop_demo_stops_the_robot_and_ends_its_dialog(page: Page, tmp_path: Path) -> None:
    with demo_server(tmp_path) as demo:
        creds = demo.credentials
        log_in(page, demo.url, creds.wizard_username, creds.wizard_password)
        page.get_by_role("button", name="Start demo visitor").click()
        console = page.locator("main.console[data-dialog]")
        expect(console).to_be_visible()
        dialog_id = console.get_attribute("data-dialog")
        # The demo robot stands at an exhibit and the console names it.
        expect(page.get_by_test_id("exhibit")).to_contain_text("at the ")
        page.locator("body").press("p")
        expect(page.get_by_test_id("turn")).to_have_text("turn 2", timeout=15_000)

        page.get_by_role("button", name="Stop demo").click()
        expect(page.get_by_test_id("turn")).to_contain_text("ended")
        wizard = Rest(demo.url, creds.wizard_token)
        ended = wizard.ok("GET", f"/api/v1/dialogs/{dialog_id}")
        assert (ended["status"], ended["end_reason"]) == ("ended", "demo_stopped")
        deadline = time.monotonic() + 30
        while True:
            visitors = wizard.ok("GET", "/api/v1/demo/visitors")
            mine = next(v for v in visitors if str(v["dialog_id"]) == dialog_id)
            if mine["status"] == "stopped" or time.monotonic() > deadline:
                break
            time.sleep(0.2)
        assert mine["status"] == "stopped"
