"""Every timestamp the API answers is RFC 3339 with a zone, on SQLite and PostgreSQL alike:
ORM and Core reads, JSON answers and exports."""

from __future__ import annotations

import csv
import io
import json
import re
from datetime import datetime
from typing import Any

from tests.fixtures.app import Api
from tests.integration.helpers import run_dialog
from tests.integration.retrain_helpers import record_dialogs, simulated_dialogs

# Anything that reads as a date and a time: it must carry its zone.
LOOKS_LIKE_A_TIME = re.compile(r"^\d{4}-\d{2}-\d{2}[T ]\d{2}:\d{2}")
RFC3339 = re.compile(r"^\d{4}-\d{2}-\d{2}T\d{2}:\d{2}:\d{2}(\.\d+)?(Z|[+-]\d{2}:\d{2})$")


def _times(value: Any, where: str = "") -> list[tuple[str, str]]:
    if isinstance(value, dict):
        return [t for key, item in value.items() for t in _times(item, f"{where}.{key}")]
    if isinstance(value, list):
        return [t for i, item in enumerate(value) for t in _times(item, f"{where}[{i}]")]
    if isinstance(value, str) and LOOKS_LIKE_A_TIME.match(value):
        return [(where, value)]
    return []


def _zoneless(found: list[tuple[str, str]]) -> list[tuple[str, str]]:
    bad = []
    for where, text in found:
        if not RFC3339.match(text) or datetime.fromisoformat(text).tzinfo is None:
            bad.append((where, text))
    return bad


def test_every_timestamp_in_every_answer_has_its_zone(api: Api) -> None:
    record_dialogs(api.database_url, simulated_dialogs(12))
    played, _ = run_dialog(api.robot, api.wizard, "robot-1", end_at=5)
    review = f"/api/v1/review/dialogs/{played}"
    assert api.admin.post(f"{review}/tags", json={"tag": "gt:museum"}).status_code == 200
    assert api.admin.post(f"{review}/notes", json={"body": "n", "turn": 1}).status_code == 201
    assert api.admin.put(f"{review}/turns/1/label", json={"label": "end"}).status_code == 200
    open_one = api.robot.post("/api/v1/dialogs", json={"robot": "robot-1"}).json()["id"]
    retrained = api.admin.post("/api/v1/models/retrain", json={"activate": True})
    assert retrained.status_code == 200, retrained.text
    answers = {}
    for path in (
        "/api/v1/dialogs",
        f"/api/v1/dialogs/{played}",
        f"/api/v1/dialogs/{open_one}",
        "/api/v1/review/dialogs",  # keyset listing: a Core read
        "/api/v1/review/dialogs?unlabeled=true",
        f"{review}",
        f"{review}/history",
        "/api/v1/review/metrics/parameters",
        "/api/v1/review/metrics/interventions?bucket=2",
        "/api/v1/models",
        "/api/v1/models/active",
        "/api/v1/tokens",
        "/api/v1/users",
        "/api/v1/audit",
    ):
        response = api.admin.get(path)
        assert response.status_code == 200, (path, response.text)
        answers[path] = response.json()
    exported = api.admin.get("/api/v1/review/export/dialogs.jsonl")
    answers["dialogs.jsonl"] = [json.loads(line) for line in exported.text.splitlines()]
    csv_text = api.admin.get("/api/v1/review/export/turns.csv").text
    answers["turns.csv"] = list(csv.DictReader(io.StringIO(csv_text)))
    found = _times(answers)
    # Each kind of timestamp was there to be seen (a list of nothing proves nothing).
    for key in (
        ".created_at",
        ".ended_at",
        ".opened_at",
        ".decided_at",
        ".observed_at",
        ".label_at",
        ".at",
        ".started_at",
    ):
        assert any(where.endswith(key) for where, _ in found), key
    assert _zoneless(found) == []
