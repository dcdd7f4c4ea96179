"""The demo visitor from the console, and supervised autonomy's countdown, in real Chromium."""

from __future__ import annotations

import json
from collections.abc import Iterator
from pathlib import Path

import pytest
from playwright.sync_api import Page, expect
from tests.e2e.conftest import ROOT, log_in, open_console, robot_of, wizard_of
from tests.e2e.demo_server import DemoServer, demo_server
from tests.e2e.helpers import LongPoll
from tests.fixtures.live_server import LiveServer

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


def _supervise(page: Page, settings: dict[str, object]) -> None:
    """Supervised-autonomy settings as the wizard would have saved them in this browser."""
    value = json.dumps(json.dumps(settings))
    page.add_init_script(f"localStorage.setItem('ozmimic.autonomy.v1', {value})")


def test_supervised_autonomy_executes_the_suggestion_after_a_visible_countdown(
    page: Page, trained: LiveServer
) -> None:
    robot = robot_of(trained)
    _supervise(page, {"supervised": True, "countdownMs": 1500, "neverAuto": ["end"]})
    dialog = robot.open_dialog()
    suggested = dialog["suggestion"]["action"]
    assert suggested != "end"
    poll = LongPoll(robot, dialog["id"])
    open_console(page, trained, dialog["id"])
    countdown = page.get_by_role("timer")
    expect(countdown).to_have_attribute("data-action", suggested)
    expect(countdown).to_contain_text("executes in")
    action = poll.join()
    assert action is not None and action["action"] == suggested
    expect(
        page.locator(f".act-button[data-act='{suggested}'][data-status='executed']")
    ).to_be_visible()


def test_never_auto_acts_wait_for_a_click(page: Page, trained: LiveServer) -> None:
    robot = robot_of(trained)
    dialog = robot.open_dialog()
    suggested = dialog["suggestion"]["action"]
    _supervise(page, {"supervised": True, "countdownMs": 800, "neverAuto": [suggested]})
    open_console(page, trained, dialog["id"])
    expect(page.locator(".countdown.idle")).to_contain_text("never auto-executed")
    page.wait_for_timeout(1500)
    assert robot.next_action(dialog["id"], wait=0) is None
    expect(page.get_by_role("timer")).to_have_count(0)


def test_escape_holds_the_countdown(page: Page, trained: LiveServer) -> None:
    robot = robot_of(trained)
    dialog = robot.open_dialog()
    _supervise(page, {"supervised": True, "countdownMs": 2500, "neverAuto": []})
    open_console(page, trained, dialog["id"])
    expect(page.get_by_role("timer")).to_be_visible()
    page.locator("body").press("Escape")
    expect(page.get_by_role("timer")).to_have_count(0)
    page.wait_for_timeout(3000)
    assert robot.next_action(dialog["id"], wait=0) is None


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
