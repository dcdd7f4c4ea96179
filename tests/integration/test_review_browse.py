"""The dialog browser's filters and keyset paging, and the replay, on SQLite and PostgreSQL."""

from __future__ import annotations

from datetime import UTC, datetime, timedelta

from tests.fixtures.app import Api
from tests.integration.helpers import run_dialog
from tests.integration.review_helpers import REVIEW, record_dialogs, refiltered, researcher


def _all_pages(client: object, limit: int, **params: object) -> list[list[int]]:
    pages, cursor = [], None
    while True:
        query = {**params, "limit": limit, **({"cursor": cursor} if cursor else {})}
        body = client.get(f"{REVIEW}/dialogs", params=query).json()  # type: ignore[attr-defined]
        pages.append([row["id"] for row in body["items"]])
        cursor = body["next_cursor"]
        if cursor is None:
            return pages


def test_keyset_pages_cover_every_dialog_once_newest_first(api: Api) -> None:
    ids = record_dialogs(api, 5)
    pages = _all_pages(researcher(api), limit=2)
    assert [len(p) for p in pages] == [2, 2, 1]
    flat = [i for page in pages for i in page]
    assert flat == sorted(ids, reverse=True)


def test_filters_combine_robot_mode_tag_user_type_date_and_unlabeled(api: Api) -> None:
    wizard_ids = record_dialogs(api, 2, metadata={"user_type": "passive"})
    other = api.as_(api.credentials.other_robot_token)
    dagger_id, _ = run_dialog(other, api.wizard, "robot-2", mode="dagger", end_at=5)
    reviewer = researcher(api)

    def ids(**params: object) -> list[int]:
        body = reviewer.get(f"{REVIEW}/dialogs", params=params)
        assert body.status_code == 200, body.text
        return sorted(row["id"] for row in body.json()["items"])

    assert ids(robot="robot-2") == [dagger_id]
    assert ids(mode="dagger") == [dagger_id]
    assert ids(mode="wizard", robot="robot-1") == wizard_ids
    assert ids(user_type="passive") == wizard_ids
    assert ids(model_version=1) == sorted([*wizard_ids, dagger_id])
    now = datetime.now(UTC)
    assert ids(created_from=(now - timedelta(hours=1)).isoformat()) == sorted(
        [*wizard_ids, dagger_id]
    )
    assert ids(created_to=(now - timedelta(hours=1)).isoformat()) == []

    tagged = reviewer.post(f"{REVIEW}/dialogs/{wizard_ids[0]}/tags", json={"tag": "gt:passive"})
    assert tagged.json() == ["gt:passive"]
    assert ids(tag="gt:passive") == [wizard_ids[0]]
    assert ids(tag="gt:passive", robot="robot-2") == []

    # Every turn was labeled by the wizard's decisions: nothing is waiting for a label...
    assert ids(unlabeled=True) == []
    reviewer.put(f"{REVIEW}/dialogs/{dagger_id}/turns/2/label", json={"label": None})
    # ...until a reviewer removes one label.
    assert ids(unlabeled=True) == [dagger_id]
    assert ids(unlabeled=False) == wizard_ids
    rows = reviewer.get(f"{REVIEW}/dialogs", params={"robot": "robot-2"}).json()["items"]
    assert rows[0]["unlabeled_turns"] == 1
    assert rows[0]["mode"] == "dagger" and rows[0]["status"] == "ended"


def test_replay_has_every_turn_with_belief_suggestion_latency_and_initial_belief(api: Api) -> None:
    [dialog_id] = record_dialogs(api, 1)
    replay = researcher(api).get(f"{REVIEW}/dialogs/{dialog_id}").json()
    detail = api.wizard.get(f"/api/v1/dialogs/{dialog_id}").json()
    assert [t["turn"] for t in replay["turns"]] == [t["turn"] for t in detail["turns"]]
    for mine, theirs in zip(replay["turns"], detail["turns"], strict=True):
        assert mine["act"] == theirs["act"] and mine["label"] == theirs["label"]
        assert mine["belief"] == theirs["belief"]
        assert mine["observation"] == theirs["observation"]
        assert mine["decision_latency_ms"] == theirs["decision_latency_ms"]
        assert mine["source"] == "wizard" and mine["changes"] == 0
    theta = api.wizard.get("/api/v1/models/1/export").json()["theta"]
    b0 = refiltered(theta, replay["turns"])[0].marginals
    for variable, dist in b0.items():
        for state, p in dist.items():
            assert abs(replay["initial_belief"][variable][state] - p) < 1e-12


def test_browse_needs_a_person_and_unknown_dialog_is_404(api: Api) -> None:
    assert api.robot.get(f"{REVIEW}/dialogs").status_code == 403
    assert api.as_(None).get(f"{REVIEW}/dialogs").status_code == 401
    missing = researcher(api).get(f"{REVIEW}/dialogs/999999")
    assert missing.status_code == 404 and missing.json()["field"] == "dialog_id"


def test_paging_a_sparse_filter_finds_every_match_between_gaps(api: Api) -> None:
    ids = record_dialogs(api, 5)
    reviewer = researcher(api)
    for dialog_id in ids[::2]:
        reviewer.post(f"{REVIEW}/dialogs/{dialog_id}/tags", json={"tag": "gt:sparse"})
    reviewer.put(f"{REVIEW}/dialogs/{ids[1]}/turns/1/label", json={"label": None})
    reviewer.put(f"{REVIEW}/dialogs/{ids[3]}/turns/2/label", json={"label": None})
    pages = _all_pages(reviewer, limit=1, tag="gt:sparse")
    assert [i for page in pages for i in page] == ids[::2][::-1]
    pages = _all_pages(reviewer, limit=1, unlabeled="true")
    assert [i for page in pages for i in page] == [ids[3], ids[1]]
    both = reviewer.get(f"{REVIEW}/dialogs", params={"tag": "gt:sparse", "unlabeled": "true"})
    assert both.json() == {"items": [], "next_cursor": None}
    none = reviewer.get(f"{REVIEW}/dialogs", params={"tag": "gt:nothing"}).json()
    assert none == {"items": [], "next_cursor": None}
