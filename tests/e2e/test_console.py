"""The wizard console in real Chromium against a real server, driven by a REST test robot."""

from __future__ import annotations

import os
import time

import pytest
from playwright.sync_api import Page, expect
from tests.e2e.conftest import ARTIFACTS, ROOT, log_in, open_console, robot_of, wizard_of
from tests.e2e.helpers import LongPoll
from tests.fixtures.live_server import LiveServer

pytestmark = pytest.mark.e2e


def belief_p(page: Page, variable: str, state: str) -> float:
    bar = page.locator(f".belief-var[data-variable='{variable}'] [data-state='{state}']")
    return float(bar.get_attribute("data-p") or "nan")


def test_live_dialog_list_belief_bars_and_a_click_reaching_the_robot(
    page: Page, server: LiveServer
) -> None:
    robot = robot_of(server)
    log_in(page, server.url, server.wizard_username, server.wizard_password)
    dialog = robot.open_dialog()
    # The list updates live: the dialog the robot just opened appears without a reload.
    link = page.locator(f".dialog-list [data-dialog='{dialog['id']}']")
    expect(link).to_be_visible()
    link.click()
    expect(page.get_by_test_id("turn")).to_have_text("turn 1")
    before = belief_p(page, "o_att", "true")

    poll = LongPoll(robot, dialog["id"])
    page.get_by_role("button", name="present This painting was made").click()
    action = poll.join()
    assert action is not None and action["action"] == "present"
    assert action["speech_act"] == "present_history"
    expect(page.locator("[data-button='present_history']")).to_have_attribute(
        "data-status", "executed"
    )

    robot.observe(dialog["id"], 1, user_act="negate", attention=False)
    expect(page.get_by_test_id("turn")).to_have_text("turn 2")
    expect(page.locator(".heard-act")).to_contain_text("negate")
    after = belief_p(page, "o_att", "true")
    assert after < before - 0.2, (before, after)
    row = page.locator(".timeline tr[data-turn='1']")
    expect(row).to_contain_text("present")
    expect(row).to_contain_text("wizard")


def test_suggestion_highlighted_and_clicking_it_sends_exactly_that_act(
    page: Page, trained: LiveServer
) -> None:
    robot, wizard_rest = robot_of(trained), wizard_of(trained)
    dialog = robot.open_dialog()
    assert dialog["suggestion"] is not None, "the retrained policy should suggest"
    suggested = dialog["suggestion"]["action"]
    open_console(page, trained, dialog["id"])

    highlighted = page.locator(".act-button[data-rank='suggested']")
    expect(highlighted.first).to_have_attribute("data-act", suggested)
    expect(page.locator(".suggestion")).to_have_attribute("data-suggested", suggested)
    expect(page.locator(".suggestion-alternatives li")).to_have_count(2)

    poll = LongPoll(robot, dialog["id"])
    highlighted.first.click()
    action = poll.join()
    assert action is not None and action["action"] == suggested and action["turn"] == 1
    detail = wizard_rest.ok("GET", f"/api/v1/dialogs/{dialog['id']}")
    first = detail["turns"][0]
    assert (first["act"], first["source"], first["label"]) == (suggested, "wizard", suggested)
    robot.observe(dialog["id"], 1, user_act="affirm", attention=True)
    expect(page.get_by_test_id("turn")).to_have_text("turn 2")
    page.screenshot(path=str(ARTIFACTS / "console.png"))
    if os.environ.get("OZMIMIC_UPDATE_SCREENSHOT"):
        # The README's picture is refreshed on request only, so test runs leave git clean.
        page.screenshot(path=str(ROOT / "docs" / "console.png"))


def test_keyboard_shortcut_decides(page: Page, server: LiveServer) -> None:
    robot = robot_of(server)
    dialog = robot.open_dialog()
    open_console(page, server, dialog["id"])
    poll = LongPoll(robot, dialog["id"])
    page.locator("body").press("m")
    action = poll.join()
    assert action is not None and action["action"] == "offer_more"
    expect(page.locator("[data-act='offer_more'][data-status]")).to_have_count(1)


def test_override_with_a_reason_is_stored_with_the_label(page: Page, trained: LiveServer) -> None:
    robot, wizard_rest = robot_of(trained), wizard_of(trained)
    dialog = robot.open_dialog()
    suggested = dialog["suggestion"]["action"]
    other = "ask_repeat" if suggested != "ask_repeat" else "present"
    open_console(page, trained, dialog["id"])
    expect(page.locator(".act-button[data-rank='suggested']").first).to_be_visible()

    page.locator(f".act-button[data-act='{other}']").first.click()
    prompt = page.get_by_role("group", name=f"Why not {suggested}?")
    expect(prompt).to_be_visible()
    prompt.get_by_role("button", name="wrong time").click()
    expect(prompt.get_by_role("button", name="wrong time")).to_have_attribute(
        "aria-pressed", "true"
    )

    deadline = time.monotonic() + 10
    turn: dict[str, object] = {}
    while time.monotonic() < deadline:
        turn = wizard_rest.ok("GET", f"/api/v1/dialogs/{dialog['id']}")["turns"][0]
        if turn["label_reason"]:
            break
        time.sleep(0.1)
    assert turn["label"] == other and turn["label_reason"] == "wrong_time"
    assert turn["act"] == other  # wizard mode: the override runs
    expect(page.locator(".timeline tr[data-turn='1']")).to_contain_text("overridden")


def test_panel_reacts_to_a_click_within_one_frame(page: Page, server: LiveServer) -> None:
    dialog = robot_of(server).open_dialog()
    open_console(page, server, dialog["id"])
    status = page.evaluate(
        """async () => {
            const button = document.querySelector("[data-button='offer_questions']");
            button.click();
            // rAF callbacks run before the next paint: the pending state must be there.
            await new Promise((resolve) => requestAnimationFrame(() => resolve()));
            return button.dataset.status ?? null;
        }"""
    )
    assert status in ("pending", "executed"), status


def test_a_click_while_the_server_restarts_is_sent_once_after_reconnect(
    page: Page, live_server: LiveServer
) -> None:
    robot, wizard_rest = robot_of(live_server), wizard_of(live_server)
    dialog = robot.open_dialog()
    open_console(page, live_server, dialog["id"])

    live_server.stop()
    expect(page.locator("[data-connection=offline]")).to_be_visible(timeout=15_000)
    page.locator("[data-button='offer_more']").click()
    expect(page.locator("[data-button='offer_more']")).to_have_attribute("data-status", "queued")
    expect(page.locator(".connection .queued")).to_contain_text("1 queued")

    live_server.start()
    poll = LongPoll(robot, dialog["id"], wait=30)
    action = poll.join()
    assert action is not None and action["action"] == "offer_more" and action["turn"] == 1
    expect(page.locator("[data-connection=online]")).to_be_visible(timeout=15_000)
    expect(page.locator("[data-button='offer_more']")).to_have_attribute("data-status", "executed")
    expect(page.locator(".connection .queued")).to_have_count(0)
    # Never twice: the turn was decided once, and the next one is still open for the wizard.
    robot.observe(dialog["id"], 1, user_act="affirm", attention=True)
    time.sleep(1.5)  # time for a duplicate resend to arrive, if the console made one
    detail = wizard_rest.ok("GET", f"/api/v1/dialogs/{dialog['id']}")
    assert detail["turn"] == 2
    assert detail["turns"][0]["act"] == "offer_more"
    assert detail["turns"][1]["act"] is None


def test_a_researcher_watches_but_cannot_decide(page: Page, server: LiveServer) -> None:
    robot = robot_of(server)
    dialog = robot.open_dialog()
    credentials = server.credentials
    log_in(page, server.url, credentials.researcher_username, credentials.researcher_password)
    page.locator(f".dialog-list [data-dialog='{dialog['id']}']").click()
    expect(page.get_by_role("note")).to_contain_text("Watching only")
    expect(page.locator("[data-button='present_history']")).to_be_disabled()
    page.locator("body").press("p")
    page.wait_for_timeout(500)
    assert robot.next_action(dialog["id"], wait=0) is None


def test_enter_accepts_the_suggestion(page: Page, trained: LiveServer) -> None:
    robot = robot_of(trained)
    dialog = robot.open_dialog()
    suggested = dialog["suggestion"]["action"]
    open_console(page, trained, dialog["id"])
    expect(page.locator(".suggestion")).to_have_attribute("data-suggested", suggested)
    poll = LongPoll(robot, dialog["id"])
    page.locator("body").press("Enter")
    action = poll.join()
    assert action is not None and action["action"] == suggested
