"""Recorded dialogs for the review tests, made through the real HTTP turn loop."""

from __future__ import annotations

from typing import Any

from tests.fixtures.app import Api
from tests.integration.helpers import run_dialog

from ozmimic.belief import BeliefTracker, DialogModel, Evidence
from ozmimic.dialogs.codec import evidence_fields as evidence_dict
from ozmimic.domain import load_domain

REVIEW = "/api/v1/review"


def record_dialogs(api: Api, count: int, **extra: Any) -> list[int]:
    """`count` wizard dialogs of 5–8 turns (the polite teacher decides), oldest first."""
    ids = []
    for i in range(count):
        dialog_id, _ = run_dialog(api.robot, api.wizard, "robot-1", end_at=5 + i % 4, **extra)
        ids.append(dialog_id)
    return ids


def researcher(api: Api) -> Any:
    return api.as_(api.credentials.researcher_token)


def retrain(api: Api, **body: Any) -> dict[str, Any]:
    response = api.admin.post("/api/v1/models/retrain", json=body)
    assert response.status_code == 200, response.text
    return response.json()  # type: ignore[no-any-return]


def refiltered(theta: dict[str, Any], turns: list[dict[str, Any]]) -> list[Any]:
    """b_0 … b_T of the recorded turns under θ, computed straight from the belief package."""
    domain = load_domain("museum")
    tracker = BeliefTracker(DialogModel.from_dict(theta, domain))
    observed = [t for t in turns if t["act"] is not None and t["observation"] is not None]
    evidence = [Evidence.from_dict(evidence_dict(t["observation"])) for t in observed]
    return tracker.filter([t["act"] for t in observed], evidence)
