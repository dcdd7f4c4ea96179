"""Wizard console latency in real Chromium against a real server (SQLite).

Three figures, medians over ROUNDS turns:
- frame: click → the button's pending state in the DOM, measured in the page
  (must be well under one 60 Hz frame, 16.7 ms);
- console: key press in the browser → the robot's long-poll returning that act;
- REST: the same decision posted directly over HTTP → the long-poll returning it
  (the baseline: what the service alone costs).
Last line: the console's latency over the REST baseline (a ratio; 1.0 = no overhead).
"""

from __future__ import annotations

import statistics
import sys
import tempfile
import threading
import time
import uuid
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path[:0] = [str(ROOT), str(ROOT / "backend")]

import httpx  # noqa: E402
from playwright.sync_api import sync_playwright  # noqa: E402
from tests.e2e.conftest import CHROMIUM, CHROMIUM_ARGS  # noqa: E402
from tests.e2e.helpers import Robot  # noqa: E402
from tests.fixtures.database import fresh_database  # noqa: E402
from tests.fixtures.live_server import LiveServer  # noqa: E402
from tests.fixtures.seeding import seed_accounts  # noqa: E402

ROUNDS = 30


class TimedPoll:
    """The robot's long-poll in a thread, parked on the server before the decision is made."""

    def __init__(self, robot: Robot, dialog_id: int) -> None:
        self._arrived: float | None = None
        self._thread = threading.Thread(target=self._run, args=(robot, dialog_id))
        self._thread.start()
        time.sleep(0.05)  # let the request reach the server and park

    def _run(self, robot: Robot, dialog_id: int) -> None:
        if robot.next_action(dialog_id, wait=20) is not None:
            self._arrived = time.monotonic()

    def arrival(self) -> float:
        self._thread.join(30)
        assert self._arrived is not None, "the act never reached the robot"
        return self._arrived


def main() -> None:
    with tempfile.TemporaryDirectory() as name, fresh_database("sqlite", Path(name)) as url:
        server = LiveServer(url, seed_accounts(url), Path(name) / "server.log")
        server.start()
        try:
            run(server)
        finally:
            server.stop()


def run(server: LiveServer) -> None:
    robot = Robot(server.url, server.robot_token, name=server.credentials.robot_name)
    # A kept-alive connection, as the browser has: the baseline must not pay TCP set-ups.
    wizard = httpx.Client(
        base_url=server.url,
        headers={"Authorization": f"Bearer {server.credentials.wizard_token}"},
        timeout=30,
    )
    rest_ms: list[float] = []
    dialog = robot.open_dialog()
    for turn in range(1, ROUNDS + 1):
        poll = TimedPoll(robot, dialog["id"])
        sent = time.monotonic()
        decided = wizard.post(
            f"/api/v1/dialogs/{dialog['id']}/decisions",
            json={"turn": turn, "action": "present"},
            headers={"Idempotency-Key": str(uuid.uuid4())},
        )
        assert decided.status_code == 200, decided.text
        rest_ms.append((poll.arrival() - sent) * 1000)
        robot.observe(dialog["id"], turn, user_act="silence", attention=True)

    console_ms: list[float] = []
    frame_ms: list[float] = []
    with sync_playwright() as playwright:
        browser = playwright.chromium.launch(executable_path=CHROMIUM, args=CHROMIUM_ARGS)
        page = browser.new_page()
        page.goto(server.url)
        page.get_by_label("Username").fill(server.wizard_username)
        page.get_by_label("Password").fill(server.wizard_password)
        page.get_by_role("button", name="Log in").click()
        dialog = robot.open_dialog()
        page.goto(f"{server.url}/#/dialogs/{dialog['id']}")
        page.wait_for_selector(f"main.console[data-dialog='{dialog['id']}'][data-turn='1']")
        for turn in range(1, ROUNDS + 1):
            key = "p" if turn % 2 else "m"
            poll = TimedPoll(robot, dialog["id"])
            sent = time.monotonic()
            page.keyboard.press(key)
            console_ms.append((poll.arrival() - sent) * 1000)
            robot.observe(dialog["id"], turn, user_act="silence", attention=True)
            page.wait_for_selector(f"main.console[data-turn='{turn + 1}']")
        for turn in range(ROUNDS + 1, 2 * ROUNDS + 1):
            frame_ms.append(
                page.evaluate(
                    """async () => {
                        const button = document.querySelector("[data-button='present_history']");
                        const start = performance.now();
                        button.click();
                        await new Promise((resolve) => {
                            const check = () =>
                                button.dataset.status ? resolve() : queueMicrotask(check);
                            check();
                        });
                        return performance.now() - start;
                    }"""
                )
            )
            robot.next_action(dialog["id"], wait=10)
            robot.observe(dialog["id"], turn, user_act="silence", attention=True)
            page.wait_for_selector(f"main.console[data-turn='{turn + 1}']")
        browser.close()

    frame = statistics.median(frame_ms)
    console = statistics.median(console_ms)
    rest = statistics.median(rest_ms)
    print(f"click → pending state in the DOM: median {frame:.2f} ms (one frame = 16.7 ms)")
    print(f"key press in the console → robot's long-poll: median {console:.1f} ms")
    print(f"decision over REST → robot's long-poll (baseline): median {rest:.1f} ms")
    print(f"console latency / REST latency: {console / rest:.2f}x")


if __name__ == "__main__":
    main()
