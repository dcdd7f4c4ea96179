"""The research workbench in real Chromium against a real server with recorded dialogs."""

from __future__ import annotations

import os
import shutil

import pytest
from playwright.sync_api import Page, expect
from tests.e2e.conftest import ARTIFACTS, ROOT, robot_of, wizard_of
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
    # Retraining (EM + model selection) may take minutes on a busy 2-core machine.
    Rest(server.url, server.admin_token, timeout=300).ok("POST", "/api/v1/models/retrain", json={})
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
    # It says which dialogs it scored: only those the version was not trained on.
    table = Rest(recorded.url, recorded.credentials.researcher_token).ok(
        "GET", f"{REVIEW}/metrics/versions/2"
    )
    expect(metrics.get_by_test_id("evaluated-on")).to_have_text(
        f"Scored on {table['evaluated_on']}."
    )
    expect(metrics.get_by_test_id("evaluated-on")).to_contain_text("not trained on")
    expect(metrics.get_by_test_id("ece")).to_contain_text(f"{table['calibration']['ece']:.3f}")
    # The reliability curve: confidence against accuracy, a point per bin.
    reliability = "[data-card=metrics] [data-chart=reliability-v2]"
    expect(page.locator(f"{reliability} canvas")).to_be_visible()
    assert page.evaluate(PAINTED_PIXELS, reliability) > 1000
    assert page.evaluate(SERIES_PIXELS, [reliability, *FIRST_SERIES_RGB]) > 20
    if table["stored"].get("theta_choice"):
        expect(metrics.get_by_test_id("theta-choice")).to_contain_text("Acts under")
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


def test_filters_survive_a_reload_and_the_back_button(page: Page, recorded: LiveServer) -> None:
    researcher = Rest(recorded.url, recorded.credentials.researcher_token)
    everything = researcher.ok("GET", f"{REVIEW}/dialogs")["items"]
    version = max(
        {d["model_version_id"] for d in everything},
        key=[d["model_version_id"] for d in everything].count,
    )
    wanted = researcher.ok(
        "GET", f"{REVIEW}/dialogs", params={"tag": "gt:demo", "model_version": version}
    )["items"]
    assert 0 < len(wanted) < len(everything)

    open_workbench(page, recorded)
    rows = page.locator(".wb-dialogs tbody tr")
    expect(rows).to_have_count(len(everything))
    expect(page.get_by_test_id("result-count")).to_have_text(f"{len(everything)} dialogs match")
    page.get_by_label("Tag").select_option("gt:demo")
    page.get_by_test_id("version-filter").select_option(str(version))
    page.get_by_role("button", name="Apply").click()

    def filtered() -> None:
        expect(rows).to_have_count(len(wanted))
        shown = [int(r.get_attribute("data-dialog") or 0) for r in rows.all()]
        assert shown == [d["id"] for d in wanted]
        count = "1 dialog matches" if len(wanted) == 1 else f"{len(wanted)} dialogs match"
        expect(page.get_by_test_id("result-count")).to_have_text(count)
        expect(page.get_by_label("Tag")).to_have_value("gt:demo")
        expect(page.get_by_test_id("version-filter")).to_have_value(str(version))

    filtered()
    assert "tag=gt%3Ademo" in page.url and f"model_version={version}" in page.url
    page.reload()
    filtered()
    # Into a dialog and back: the list is the filtered one still.
    rows.first.get_by_role("link").click()
    expect(page.locator(".wb-replay")).to_be_visible()
    page.go_back()
    filtered()
    page.go_back()  # before Apply: every dialog again
    expect(rows).to_have_count(len(everything))
    expect(page.get_by_label("Tag")).to_have_value("")


def test_a_filter_error_clears_the_rows_and_says_why(page: Page, recorded: LiveServer) -> None:
    open_workbench(page, recorded)
    rows = page.locator(".wb-dialogs tbody tr")
    expect(rows.first).to_be_visible()
    page.evaluate("window.location.hash = '#/workbench?model_version=abc'")
    expect(page.get_by_role("alert")).to_contain_text("Filter not applied")
    expect(rows).to_have_count(0)
    expect(page.get_by_test_id("result-count")).to_have_count(0)


def test_the_version_picker_lists_ids_and_marks_the_active_one(
    page: Page, recorded: LiveServer
) -> None:
    versions = Rest(recorded.url, recorded.credentials.researcher_token).ok("GET", "/api/v1/models")
    active = [v["id"] for v in versions if v["active"]]
    assert len(active) == 1 and len(versions) >= 2
    open_workbench(page, recorded)
    options = page.get_by_test_id("version-filter").locator("option")
    expect(options).to_have_count(len(versions) + 1)
    values = [o.get_attribute("value") for o in options.all()]
    assert values == ["", *[str(v["id"]) for v in sorted(versions, key=lambda v: -v["id"])]]
    for option in options.all()[1:]:
        text = option.inner_text()
        assert text.startswith(f"v{option.get_attribute('value')}")
        is_active = option.get_attribute("value") == str(active[0])
        assert ("(active)" in text) == is_active, text

    # The dashboard names versions by id everywhere, the active one marked the same way.
    page.goto(f"{recorded.url}/#/workbench/dashboard")
    trained = [v["id"] for v in versions if v["has_policy"]]
    expect(page.locator("[data-card=accuracy] .wb-versions-shown")).to_contain_text(
        ", ".join(f"v{i}" + (" (active)" if i == active[0] else "") for i in trained)
    )
    picker = page.get_by_test_id("metrics-version").locator("option")
    expect(picker).to_have_count(len(trained))
    if active[0] in trained:
        expect(picker.filter(has_text="(active)")).to_have_attribute("value", str(active[0]))


# Last: it retrains a second version and records one more dialog.
def test_two_versions_side_by_side_on_the_dialogs_neither_trained_on(
    page: Page, recorded: LiveServer
) -> None:
    admin = Rest(recorded.url, recorded.admin_token, timeout=300)
    second = admin.ok("POST", "/api/v1/models/retrain", json={})["version"]
    assert second["has_policy"]
    teach(robot_of(recorded), wizard_of(recorded), dialogs=1, script=SCRIPT)
    researcher = Rest(recorded.url, recorded.credentials.researcher_token)
    trained = [v["id"] for v in researcher.ok("GET", "/api/v1/models") if v["has_policy"]]
    first = min(trained)
    expected = researcher.ok(
        "GET", f"{REVIEW}/metrics/compare", params={"a": first, "b": second["id"]}
    )

    open_workbench(page, recorded, "#/workbench/dashboard")
    card = page.locator("[data-card=compare]")
    card.get_by_test_id("compare-a").select_option(str(first))
    card.get_by_test_id("compare-b").select_option(str(second["id"]))
    tables = card.locator(".wb-table3")
    expect(tables).to_have_count(2)
    expect(tables.nth(0)).to_have_attribute("data-version", str(first))
    expect(tables.nth(1)).to_have_attribute("data-version", str(second["id"]))
    expect(card.get_by_test_id("compare-evaluated-on")).to_have_text(
        f"Both scored on {expected['evaluated_on']}."
    )
    expect(card.get_by_test_id("compare-evaluated-on")).to_contain_text("neither version")
    for table in tables.all():
        expect(table.locator(".wb-per-act tbody tr").first).to_be_visible()
        expect(table.locator("[data-chart^=reliability] canvas")).to_be_visible()
    # Per-act differences: a row per act of either table, B − A.
    acts = set(expected["a"]["labels"]) | set(expected["b"]["labels"])
    expect(card.locator(".wb-act-diff tbody tr[data-act]:not([data-act=''])")).to_have_count(
        len(acts)
    )
    page.screenshot(path=str(ARTIFACTS / "workbench-compare.png"), full_page=True)
