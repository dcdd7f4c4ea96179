"""The demo visitor from the console, and the server's supervised mode, in real Chromium."""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path

import pytest
from playwright.sync_api import Page, expect
from tests.e2e.conftest import ROOT, log_in, open_console, robot_of, wizard_of
from tests.e2e.demo_server import DemoServer, demo_server
from tests.e2e.helpers import LongPoll, Rest
from tests.fixtures.live_server import LiveServer
from tests.fixtures.supervised import deadline_of

pytestmark = pytest.mark.e2e


@pytest.fixture
def demo(tmp_path: Path) -> Iterator[DemoServer]:
    with demo_server(tmp_path) as server:
        yield server


def test_a_newcomer_starts_a_demo_visitor_and_runs_the_loop(page: Page, demo: DemoServer) -> None:
    log_in(page, demo.url, demo.credentials.wizard_username, demo.credentials.wizard_password)
    page.get_by_role("combobox", name="visitor").select_option("chatter")
    page.get_by_role("button", name="Start demo visitor").click()
    console = page.locator("main.console[data-dialog]")
    expect(console).to_be_visible()
    expect(page.locator(".console-header h2")).to_contain_text("demo-chatter-")

    for turn, key in enumerate(["p", "q", "p"], start=1):
        expect(page.get_by_test_id("turn")).to_have_text(f"turn {turn}")
        page.locator("body").press(key)
        # The simulated visitor answers; the turn advances and what it said shows.
        expect(page.get_by_test_id("turn")).to_have_text(f"turn {turn + 1}", timeout=15_000)
    expect(page.locator(".heard-act")).not_to_have_text("nothing yet")
    expect(page.locator(".timeline tbody tr")).to_have_count(4)
    page.screenshot(path=str(ROOT / "test-artifacts" / "demo-visitor.png"), full_page=True)


def _switch_to_supervised(wizard: Rest, dialog_id: int) -> None:
    switched = wizard.ok("PATCH", f"/api/v1/dialogs/{dialog_id}", json={"mode": "supervised"})
    assert switched["mode"] == "supervised" and switched["pending"] is not None


def test_supervised_mode_shows_the_servers_clock_and_the_robot_gets_the_proposal(
    page: Page, trained: LiveServer
) -> None:
    """The wizard switches a waiting dialog to supervised from the console: the server proposes
    the policy's act, the console shows the server's deadline, and at that deadline the
    server commits it (a policy turn, not a label)."""
    robot, wizard = robot_of(trained), wizard_of(trained)
    dialog = robot.open_dialog()
    suggested = dialog["suggestion"]["action"]
    poll = LongPoll(robot, dialog["id"])
    open_console(page, trained, dialog["id"])
    page.get_by_role("button", name="supervised", exact=True).click()
    countdown = page.get_by_role("timer")
    expect(countdown).to_have_attribute("data-action", suggested)
    expect(countdown).to_contain_text("executes in")
    pending = wizard.ok("GET", f"/api/v1/dialogs/{dialog['id']}")["pending"]
    assert pending["action"] == suggested and pending["waiting_for"] == "deadline"
    action = poll.join()
    assert action is not None and (action["action"], action["source"]) == (suggested, "policy")
    assert poll.received_at is not None and poll.received_at >= deadline_of(pending) - 0.05
    turn = wizard.ok("GET", f"/api/v1/dialogs/{dialog['id']}")["turns"][0]
    assert (turn["provenance"], turn["mode"], turn["label"]) == ("deadline", "supervised", None)
    expect(page.get_by_test_id("proposal")).to_have_count(0)
    expect(page.locator(".mode-switch .mode.active")).to_have_text("supervised")


def test_with_the_console_closed_the_robot_still_gets_its_act_at_the_deadline(
    page: Page, trained: LiveServer
) -> None:
    robot, wizard = robot_of(trained), wizard_of(trained)
    dialog = robot.open_dialog()
    suggested = dialog["suggestion"]["action"]
    open_console(page, trained, dialog["id"])
    # The clock starts once the console watches (logging in may outlast a 3 s countdown).
    _switch_to_supervised(wizard, dialog["id"])
    expect(page.get_by_role("timer")).to_have_attribute("data-action", suggested)
    page.context.close()  # nobody watches any more
    pending = wizard.ok("GET", f"/api/v1/dialogs/{dialog['id']}")["pending"]
    assert pending is not None and pending["deadline"] is not None
    poll = LongPoll(robot, dialog["id"])
    action = poll.join()
    assert action is not None and (action["action"], action["source"]) == (suggested, "policy")
    assert poll.received_at is not None and poll.received_at >= deadline_of(pending) - 0.05


def test_escape_holds_the_servers_clock(page: Page, trained: LiveServer) -> None:
    robot, wizard = robot_of(trained), wizard_of(trained)
    dialog = robot.open_dialog()
    open_console(page, trained, dialog["id"])
    _switch_to_supervised(wizard, dialog["id"])
    expect(page.get_by_role("timer")).to_be_visible()
    page.locator("body").press("Escape")
    expect(page.get_by_test_id("proposal")).to_have_attribute("data-held", "true")
    expect(page.get_by_test_id("proposal")).to_contain_text("held")
    expect(page.get_by_role("timer")).to_have_count(0)
    pending = wizard.ok("GET", f"/api/v1/dialogs/{dialog['id']}")["pending"]
    assert pending["held"] is True and pending["deadline"] is None
    page.wait_for_timeout(3500)  # past the countdown the server would have run
    assert robot.next_action(dialog["id"], wait=0) is None
    # The wizard's decision ends the hold: it runs, and it is the turn's label.
    page.locator(".act-button[data-act='ask_repeat']").first.click()
    action = robot.next_action(dialog["id"], wait=5)
    assert action is not None and (action["action"], action["source"]) == ("ask_repeat", "wizard")


def test_dagger_policy_turn_the_click_becomes_the_label(page: Page, trained: LiveServer) -> None:
    robot, wizard = robot_of(trained), wizard_of(trained)
    dialog = robot.open_dialog(mode="dagger", beta=0.0)  # β = 0: the policy acts every turn
    suggested = dialog["suggestion"]["action"]
    action = robot.next_action(dialog["id"], wait=5)
    assert action is not None and action["source"] == "policy" and action["action"] == suggested
    open_console(page, trained, dialog["id"])
    expect(page.locator(".dagger-turn")).to_contain_text("the policy acts this turn")

    other = "ask_repeat" if suggested != "ask_repeat" else "present"
    page.locator(f".act-button[data-act='{other}']").first.click()
    expect(page.locator(f".act-button[data-act='{other}'][data-status='labelled']")).to_be_visible()
    turn = wizard.ok("GET", f"/api/v1/dialogs/{dialog['id']}")["turns"][0]
    assert (turn["act"], turn["source"], turn["label"]) == (suggested, "policy", other)


def test_switching_to_autonomous_takes_the_waiting_turn_and_replay_shows_each_turns_mode(
    page: Page, trained: LiveServer
) -> None:
    """The mode switch acts on the turn the robot waits for (its long-poll returns the
    policy's act at once); the list shows the current mode, the replay each turn's own."""
    robot = robot_of(trained)
    dialog = robot.open_dialog()
    open_console(page, trained, dialog["id"])
    page.locator("body").press("Enter")  # turn 1: the wizard accepts the suggestion
    first = robot.next_action(dialog["id"], wait=5)
    assert first is not None and first["source"] == "wizard"
    robot.observe(dialog["id"], 1, user_act="affirm", attention=True)
    expect(page.get_by_test_id("turn")).to_have_text("turn 2")

    poll = LongPoll(robot, dialog["id"])
    page.get_by_role("button", name="autonomous", exact=True).click()
    second = poll.join()
    assert second is not None and (second["turn"], second["source"]) == (2, "policy")
    expect(page.locator(f".dialog-list [data-dialog='{dialog['id']}']")).to_contain_text(
        "autonomous"
    )

    page.goto(f"{trained.url}/#/workbench/dialogs/{dialog['id']}")
    provenance = page.locator(".wb-turns tr[data-turn] [data-testid=provenance]")
    expect(provenance).to_have_count(2)
    expect(provenance.nth(0)).to_have_text("accept · wizard")
    expect(provenance.nth(1)).to_have_text("policy · autonomous")
