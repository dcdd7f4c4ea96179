"""Real headless Chromium (Debian's, never a downloaded build) against a real server."""

from __future__ import annotations

import re
from collections.abc import Iterator
from pathlib import Path

import pytest
from playwright.sync_api import Browser, Page, expect, sync_playwright
from tests.e2e.helpers import Rest, Robot, teach
from tests.fixtures.database import fresh_database
from tests.fixtures.live_server import LiveServer
from tests.fixtures.seeding import seed_accounts

CHROMIUM = "/usr/bin/chromium"
CHROMIUM_ARGS = [
    "--no-sandbox",
    "--disable-gpu",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
]
ROOT = Path(__file__).resolve().parents[2]
ARTIFACTS = ROOT / "test-artifacts"
DIST_INDEX = ROOT / "frontend" / "dist" / "index.html"


def pytest_collection_modifyitems(items: list[pytest.Item]) -> None:
    for item in items:
        if "tests/e2e/" in str(item.fspath).replace("\\", "/"):
            item.add_marker(pytest.mark.e2e)


@pytest.fixture(scope="session")
def browser() -> Iterator[Browser]:
    assert DIST_INDEX.is_file(), "build the console first: make frontend"
    with sync_playwright() as playwright:
        browser = playwright.chromium.launch(executable_path=CHROMIUM, args=CHROMIUM_ARGS)
        yield browser
        browser.close()


@pytest.fixture
def page(browser: Browser, request: pytest.FixtureRequest) -> Iterator[Page]:
    context = browser.new_context(viewport={"width": 1400, "height": 1000})
    page = context.new_page()
    page.set_default_timeout(10_000)
    yield page
    if page.is_closed():  # the test closed the console itself
        return
    ARTIFACTS.mkdir(exist_ok=True)
    name = re.sub(r"[^A-Za-z0-9_.-]+", "_", request.node.name)
    page.screenshot(path=str(ARTIFACTS / f"{name}.png"), full_page=True)
    context.close()


@pytest.fixture(scope="module")
def server(tmp_path_factory: pytest.TempPathFactory) -> Iterator[LiveServer]:
    """One real server per test module (starting one costs seconds; each test opens its own
    dialogs); tests that stop or restart a server use the per-test `live_server`."""
    directory = tmp_path_factory.mktemp("console-server")
    with fresh_database("sqlite", directory) as url:
        live = LiveServer(url, seed_accounts(url), directory / "server.log")
        live.start()
        try:
            yield live
        finally:
            live.stop()


def robot_of(server: LiveServer) -> Robot:
    return Robot(server.url, server.robot_token, name=server.credentials.robot_name)


def wizard_of(server: LiveServer) -> Rest:
    return Rest(server.url, server.credentials.wizard_token)


def admin_of(server: LiveServer) -> Rest:
    return Rest(server.url, server.admin_token)


# The teacher the suggestion tests train the policy on: present, then offer more, then end.
TEACHER_SCRIPT = ["present", "offer_more", "end"]


@pytest.fixture(scope="module")
def trained(server: LiveServer) -> LiveServer:
    """The shared server with a policy learned from a consistent teacher's dialogs."""
    teach(robot_of(server), wizard_of(server), dialogs=4, script=TEACHER_SCRIPT)
    # Retraining (EM + model selection) may take a while on a busy 2-core machine.
    Rest(server.url, server.admin_token, timeout=300).ok("POST", "/api/v1/models/retrain", json={})
    return server


def log_in(page: Page, base_url: str, username: str, password: str, path: str = "/") -> None:
    page.goto(f"{base_url}{path}")
    page.get_by_label("Username").fill(username)
    page.get_by_label("Password").fill(password)
    page.get_by_role("button", name="Log in").click()
    expect(page.locator("[data-connection=online]")).to_be_visible()


def open_console(page: Page, server: LiveServer, dialog_id: int) -> None:
    log_in(page, server.url, server.wizard_username, server.wizard_password)
    page.locator(f".dialog-list [data-dialog='{dialog_id}']").click()
    expect(page.locator(f"main.console[data-dialog='{dialog_id}']")).to_be_visible()
