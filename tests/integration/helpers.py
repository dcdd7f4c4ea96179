"""Drive dialogs through the HTTP API in tests (scripted wizard, simple visitor)."""

from __future__ import annotations

from typing import Any

import httpx

from ozmimic.policy import get_teacher

# A short visitor script: interested for a few turns, then done (the rest: silence).
EARLY_REPLIES = {"offer_more": "affirm", "offer_questions": "ask_on-topic"}
LATE_REPLIES = {"offer_more": "negate", "offer_questions": "negate", "present": "request_stop"}


def visitor_reply(turn: int, act: str) -> str:
    replies = EARLY_REPLIES if turn <= 5 else LATE_REPLIES
    return replies.get(act, "silence")


class _Belief:
    def __init__(self, marginals: dict[str, dict[str, float]]) -> None:
        self.marginals = marginals


def run_dialog(
    robot: Any, wizard: Any, robot_name: str, mode: str = "wizard", end_at: int = 8, **extra: Any
) -> tuple[int, list[dict[str, Any]]]:
    """One full dialog: the polite teacher decides, and says `end` at turn `end_at` at the
    latest (a scripted teacher may loop with this scripted visitor). Returns (id, results)."""
    teacher = get_teacher("polite")
    created = robot.post("/api/v1/dialogs", json={"robot": robot_name, "mode": mode, **extra})
    assert created.status_code == 201, created.text
    dialog = created.json()
    belief, previous, results = dialog["belief"], None, []
    for turn in range(1, end_at + 2):
        wanted = teacher.decide(_Belief(belief), previous)  # type: ignore[arg-type]
        if turn >= end_at:
            wanted = "end"
        decision = wizard.post(
            f"/api/v1/dialogs/{dialog['id']}/decisions", json={"turn": turn, "action": wanted}
        )
        assert decision.status_code == 200, decision.text
        action = robot.get(f"/api/v1/dialogs/{dialog['id']}/next-action")
        assert action.status_code == 200, action.text
        act = action.json()["action"]
        observation = {"turn": turn, "user_act": visitor_reply(turn, act), "attention": True}
        result = robot.post(
            f"/api/v1/dialogs/{dialog['id']}/observations",
            json=observation,
            headers={"Idempotency-Key": f"{dialog['id']}-{turn}"},
        )
        assert result.status_code == 200, result.text
        body = result.json()
        results.append({"action": action.json(), "decision": decision.json(), **body})
        belief, previous = body["belief"], act
        if body["done"]:
            return dialog["id"], results
    ended = robot.post(f"/api/v1/dialogs/{dialog['id']}/end", json={"reason": "test"})
    assert ended.status_code == 200
    return dialog["id"], results


def error_of(response: httpx.Response) -> dict[str, Any]:
    body: dict[str, Any] = response.json()
    assert {"error", "message", "field"} <= set(body), body
    return body
