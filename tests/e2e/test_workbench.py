"""The research workbench in real Chromium against a real server with recorded dialogs."""

from __future__ import annotations

import os
import shutil

import pytest
from playwright.sync_api import Page, expect
from tests.e2e.conftest import ARTIFACTS, ROOT, admin_of, robot_of, wizard_of
from tests.e2e.helpers import Rest, teach
from tests.fixtures.live_server import LiveServer

SCRIPT = ["present", "offer_more", "present", "offer_questions", "end"]
REVIEW = "/api/v1/review"

# Non-blank pixels of a chart's canvas: drawn axes, grid and series lines, not an empty box.
PAINTED_PIXELS = """(selector) => {
  const canvas = document.querySelector(selector + ' canvas');
  if (!canvas) return 0;
  const { data } = canvas.getContext('2d').getImageData(0, 0, canvas.width, canvas.height);
  let painted = 0;
  for (let i = 3; i < data.length; i += 4) if (data[i] > 0) painted++;
  return painted;
}"""

# Pixels of one series colour (uPlot draws the first series in the palette's first colour).
SERIES_PIXELS = """([selector, r, g, b]) => {
  const canvas = document.querySelector(selector + ' canvas');
  const { data } = canvas.getContext('2d').getImageData(0, 0, canvas.width, canvas.height);
  let hits = 0;
  for (let i = 0; i < data.length; i += 4) {
    const near = Math.abs(data[i] - r) < 30 && Math.abs(data[i + 1] - g) < 30
      && Math.abs(data[i + 2] - b) < 30;
    if (near && data[i + 3] > 200) hits++;
  }
  return hits;
}"""
FIRST_SERIES_RGB = (0x2F, 0x7E, 0xD8)


@pytest.fixture(scope="module")
def recorded(server: LiveServer) -> LiveServer:
    """Four taught dialogs, a retrained version 2 with a policy, one tagged subset."""
    teach(robot_of(server), wizard_of(server), dialogs=4, script=SCRIPT)
    admin_of(server).ok("POST", "/api/v1/models/retrain", json={})
    researcher = Rest(server.url, server.credentials.researcher_token)
    for page in researcher.ok("GET", f"{REVIEW}/dialogs")["items"][:2]:
        researcher.ok("POST", f"{REVIEW}/dialogs/{page['id']}/tags", json={"tag": "gt:demo"})
    # A dialog run with the trained policy's suggestions, so interventions can be counted.
    teach(robot_of(server), wizard_of(server), dialogs=1, script=SCRIPT)
    return server


def open_workbench(page: Page, server: LiveServer, path: str = "#/workbench") -> None:
    page.goto(f"{server.url}/{path}")
    page.get_by_label("Username").fill(server.credentials.researcher_username)
    page.get_by_label("Password").fill(server.credentials.researcher_password)
    page.get_by_role("button", name="Log in").click()
    expect(page.locator(".workbench")).to_be_visible()


def test_open_a_dialog_relabel_a_turn_and_see_the_label_history(
    page: Page, recorded: LiveServer
) -> None:
    open_workbench(page, recorded)
    rows = page.locator(".wb-dialogs tbody tr")
    expect(rows).to_have_count(5)
    first_id = rows.first.get_attribute("data-dialog")
    rows.first.get_by_role("link").click()
    expect(page.locator(f".wb-replay[data-dialog='{first_id}']")).to_be_visible()
    turns = page.locator(".wb-turns tbody tr[data-turn]")
    expect(turns).to_have_count(len(SCRIPT))
    expect(page.locator("[data-chart=belief] canvas")).to_be_visible()
    assert page.evaluate(PAINTED_PIXELS, "[data-chart=belief]") > 1000
    assert page.evaluate(SERIES_PIXELS, ["[data-chart=belief]", *FIRST_SERIES_RGB]) > 50

    row = page.locator(".wb-turns tr[data-turn='2']")
    expect(row.get_by_label("label of turn 2")).to_have_value("offer_more")
    row.get_by_label("label of turn 2").select_option("ask_repeat")
    row.get_by_role("button", name="Save").click()
    expect(row.locator(".wb-label-by")).to_have_text("researcher:researcher")
    row.get_by_role("button", name="history (1)").click()
    history = page.locator(".wb-history[data-history-turn='2'] li")
    expect(history).to_have_count(1)
    expect(history.first).to_contain_text("researcher:researcher")
    expect(history.first).to_contain_text('"offer_more"')
    expect(history.first).to_contain_text("(by wizard:wizard-token)")
    expect(history.first).to_contain_text('"ask_repeat"')

    # The counterfactual column: what the polite teacher would have done at each turn.
    page.get_by_test_id("counterfactual").select_option("teacher:polite")
    expect(page.locator(".wb-cf")).to_have_count(len(SCRIPT))

    # Stored through the API, with the replaced label kept.
    researcher = Rest(recorded.url, recorded.credentials.researcher_token)
    events = researcher.ok("GET", f"{REVIEW}/dialogs/{first_id}/history", params={"turn": 2})
    assert [(e["old_value"], e["new_value"]) for e in events] == [("offer_more", "ask_repeat")]
    page.screenshot(path=str(ARTIFACTS / "workbench-replay.png"), full_page=True)


def test_dashboard_draws_the_lifetime_charts_and_table_3(page: Page, recorded: LiveServer) -> None:
    open_workbench(page, recorded, "#/workbench/dashboard")
    metrics = page.locator("[data-card=metrics]")
    expect(metrics.locator(".wb-per-act tbody tr").first).to_be_visible()
    acts = metrics.locator(".wb-per-act tbody tr td:first-child").all_inner_texts()
    assert {"present", "offer_more", "end"} <= set(acts)
    expect(metrics.locator(".wb-confusion tbody tr")).to_have_count(len(acts))
    for chart in ("parameters", "accuracy", "interventions"):
        expect(page.locator(f"[data-chart={chart}] canvas")).to_be_visible()
    # Fig. 4 has a point per version; Fig. 5 one per trained version on the gt:demo subset.
    page.wait_for_function(
        "(s) => document.querySelectorAll(s).length > 0", arg="[data-chart=accuracy] canvas"
    )
    for chart in ("parameters", "accuracy", "interventions"):
        assert page.evaluate(PAINTED_PIXELS, f"[data-chart={chart}]") > 1000, chart
    assert page.evaluate(SERIES_PIXELS, ["[data-chart=parameters]", *FIRST_SERIES_RGB]) > 20
    expect(page.locator("[data-card=accuracy] input")).to_have_value("gt:demo")
    ARTIFACTS.mkdir(exist_ok=True)
    page.screenshot(path=str(ARTIFACTS / "workbench-dashboard.png"), full_page=True)
    if os.environ.get("OZMIMIC_UPDATE_SCREENSHOT"):
        # The README's picture is refreshed on request only, so test runs leave git clean.
        shutil.copyfile(ARTIFACTS / "workbench-dashboard.png", ROOT / "docs" / "workbench.png")
