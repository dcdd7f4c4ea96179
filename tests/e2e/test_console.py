"""The wizard console in real Chromium against a real server, driven by a REST test robot."""

from __future__ import annotations

import os
import time
from typing import Any

import pytest
from playwright.sync_api import Page, expect
from tests.e2e.conftest import ARTIFACTS, ROOT, log_in, open_console, robot_of, wizard_of
from tests.e2e.helpers import LongPoll, Rest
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
    prompt = page.get_by_role("group", name=f"Turn 1: why not {suggested}?")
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


def _stored_turn(
    rest: Rest, dialog_id: int, number: int, until: str | None = None
) -> dict[str, Any]:
    """Turn `number` as the service stores it (waiting up to 10 s for field `until` to be set)."""
    deadline = time.monotonic() + 10
    while True:
        turns = rest.ok("GET", f"/api/v1/dialogs/{dialog_id}")["turns"]
        turn = next(t for t in turns if t["turn"] == number)
        if until is None or turn[until] or time.monotonic() > deadline:
            return turn  # type: ignore[no-any-return]
        time.sleep(0.1)


def test_after_a_mouse_click_enter_sends_the_suggestion_not_the_focused_button(
    page: Page, trained: LiveServer
) -> None:
    robot, wizard_rest = robot_of(trained), wizard_of(trained)
    dialog = robot.open_dialog()
    first = dialog["suggestion"]["action"]
    patches: list[str] = []
    page.on("request", lambda r: patches.append(r.url) if r.method == "PATCH" else None)
    open_console(page, trained, dialog["id"])

    # Turn 1: a mouse click on the suggested button; the panel takes the focus back.
    clicked = page.locator(".act-button[data-rank='suggested']").first
    button_id = clicked.get_attribute("data-button")
    poll = LongPoll(robot, dialog["id"])
    clicked.click()
    action = poll.join()
    assert action is not None and action["action"] == first
    assert page.evaluate("document.activeElement.classList.contains('panel')")
    robot.observe(dialog["id"], 1, user_act="affirm", attention=True)
    expect(page.get_by_test_id("turn")).to_have_text("turn 2")

    second = wizard_rest.ok("GET", f"/api/v1/dialogs/{dialog['id']}")["suggestion"]["action"]
    assert second != first, "the teacher's script never repeats an act, nor should its policy"
    expect(page.locator(".suggestion")).to_have_attribute("data-suggested", second)
    expect(page.get_by_test_id("enter-hint")).to_contain_text(f"sends {second}")
    expect(page.locator(f".act-button[data-enter][data-act='{second}']")).to_have_count(1)

    # Turn 2: the old console's trap, the previous turn's button focused; Enter still accepts.
    page.locator(f"[data-button='{button_id}']").focus()
    poll = LongPoll(robot, dialog["id"])
    page.keyboard.press("Enter")
    action = poll.join()
    assert action is not None and (action["turn"], action["action"]) == (2, second)
    stored = _stored_turn(wizard_rest, dialog["id"], 2)
    assert (stored["act"], stored["label"], stored["source"]) == (second, second, "wizard")
    assert stored["suggestion"]["action"] == stored["label"], "stored as an override"
    assert stored["label_reason"] is None
    assert stored["provenance"] == "accept"  # the wizard's explicit accept: a label
    expect(page.locator(".timeline tr[data-turn='2']")).to_contain_text("accepted")
    expect(page.get_by_role("group", name="Turn 2:")).to_have_count(0)

    # Turn 3: a focused mode button is not re-clicked either (no PATCH, mode unchanged).
    robot.observe(dialog["id"], 2, user_act="affirm", attention=True)
    expect(page.get_by_test_id("turn")).to_have_text("turn 3")
    third = wizard_rest.ok("GET", f"/api/v1/dialogs/{dialog['id']}")["suggestion"]["action"]
    page.get_by_role("button", name="dagger", exact=True).focus()
    poll = LongPoll(robot, dialog["id"])
    page.keyboard.press("Enter")
    action = poll.join()
    assert action is not None and (action["turn"], action["action"]) == (3, third)
    assert patches == []
    assert wizard_rest.ok("GET", f"/api/v1/dialogs/{dialog['id']}")["mode"] == "wizard"


def test_question_mark_shows_every_key(page: Page, server: LiveServer) -> None:
    robot = robot_of(server)
    dialog = robot.open_dialog()
    open_console(page, server, dialog["id"])
    keys = page.locator(".act-button kbd").all_inner_texts()
    assert len(keys) > 10 and len(set(keys)) == len(keys)

    page.keyboard.press("?")
    keymap = page.get_by_role("dialog", name="Keyboard shortcuts")
    expect(keymap).to_be_visible()
    for key in ["Enter", "Esc", "?", *keys]:
        expect(keymap.locator(f"tr[data-key='{key}']")).to_have_count(1)
    expect(keymap.locator("tr[data-key]")).to_have_count(len(keys) + 3)
    expect(keymap.locator("tr[data-key='Enter']")).to_contain_text("accept the suggestion")

    page.keyboard.press("p")  # the key map is open: a button's key does nothing
    page.keyboard.press("Escape")
    expect(keymap).to_have_count(0)
    page.wait_for_timeout(300)
    assert robot.next_action(dialog["id"], wait=0) is None


def test_the_override_prompt_names_its_turn_keeps_the_panel_still_and_takes_words(
    page: Page, trained: LiveServer
) -> None:
    robot, wizard_rest = robot_of(trained), wizard_of(trained)
    dialog = robot.open_dialog()
    suggested = dialog["suggestion"]["action"]
    other = "ask_repeat" if suggested != "ask_repeat" else "present"
    open_console(page, trained, dialog["id"])
    expect(page.locator(".act-button[data-rank='suggested']").first).to_be_visible()
    panel = page.locator(".panel")
    before = panel.bounding_box()

    page.locator(f".act-button[data-act='{other}']").first.click()
    prompt = page.get_by_role("group", name=f"Turn 1: why not {suggested}?")
    expect(prompt).to_be_visible()
    expect(prompt).to_contain_text(f"Turn 1: sent {other}, not the suggested {suggested}")
    assert panel.bounding_box() == before, "the prompt moved the panel"

    prompt.get_by_role("button", name="wrong time").click()
    words = prompt.get_by_label("Reason for turn 1 in your words")
    words.fill("the visitor was already leaving")
    words.press("Enter")
    stored = _stored_turn(wizard_rest, dialog["id"], 1, until="label_reason")
    assert stored["label_reason"] == "wrong_time: the visitor was already leaving"
    assert (stored["act"], stored["label"]) == (other, other)
    expect(prompt.get_by_role("button", name="wrong time")).to_have_attribute(
        "aria-pressed", "true"
    )

    # The next turn opens: the prompt still says which turn it is about ...
    robot.observe(dialog["id"], 1, user_act="affirm", attention=True)
    expect(page.get_by_test_id("turn")).to_have_text("turn 2")
    expect(prompt).to_be_visible()
    # ... and goes once the wizard has decided that next turn.
    page.keyboard.press("Enter")
    expect(prompt).to_have_count(0)
    assert panel.bounding_box() == before
    assert _stored_turn(wizard_rest, dialog["id"], 2, until="act")["act"] is not None


def test_the_header_is_not_live_while_the_browser_is_offline(
    page: Page, server: LiveServer
) -> None:
    log_in(page, server.url, server.wizard_username, server.wizard_password)
    badge = page.locator(".app-header .connection")
    expect(badge).to_have_text("● live")
    page.context.set_offline(True)
    expect(badge).to_have_attribute("data-connection", "offline")
    expect(badge).not_to_contain_text("live")
    page.context.set_offline(False)
    expect(badge).to_have_attribute("data-connection", "online", timeout=15_000)
    expect(badge).to_have_text("● live")
