"""/health, /ready, /metrics, request ids and JSON logs."""

from __future__ import annotations

import json
import re

import httpx
from tests.fixtures.app import Api
from tests.fixtures.live_server import LiveServer
from tests.integration.helpers import run_dialog


def _metric(text: str, name: str, **labels: str) -> float:
    """The value of one sample in Prometheus text format (0 if absent)."""
    total = 0.0
    for line in text.splitlines():
        if line.startswith("#") or not line.startswith(name):
            continue
        match = re.match(r"^([a-zA-Z_:]+)(\{.*\})? (\S+)$", line)
        if not match or match.group(1) != name:
            continue
        found = dict(re.findall(r'(\w+)="([^"]*)"', match.group(2) or ""))
        if all(found.get(k) == v for k, v in labels.items()):
            total += float(match.group(3))
    return total


def test_health_answers_anyone_and_ready_anyone_named(api: Api) -> None:
    # The test client is not on loopback ("testclient"), as a caller through a proxy is not.
    health = api.client.get("/health")
    assert health.status_code == 200 and health.json()["status"] == "ok"
    assert api.client.get("/ready").status_code == 401
    ready = api.as_(api.credentials.robot_token).get("/ready")
    assert ready.status_code == 200
    assert ready.json() == {"status": "ready", "database": True, "model": True, "message": None}


def test_ready_needs_no_credentials_on_this_machine(shared_live_server: LiveServer) -> None:
    ready = httpx.get(f"{shared_live_server.url}/ready", timeout=30)
    assert ready.status_code == 200 and ready.json()["status"] == "ready"


def test_the_schema_and_its_docs_need_credentials(api: Api) -> None:
    for path in ("/openapi.json", "/docs"):
        refused = api.client.get(path)
        assert refused.status_code == 401, path
        assert "Bearer" in refused.json()["message"]
    schema = api.as_(api.credentials.researcher_token).get("/openapi.json")
    assert schema.status_code == 200
    assert "/api/v1/dialogs/{dialog_id}/observations" in schema.json()["paths"]
    docs = api.as_(api.credentials.robot_token).get("/docs")
    assert docs.status_code == 200 and "swagger-ui" in docs.text
    assert "redoc" not in api.client.get("/redoc").text.lower()  # the console, not ReDoc


def test_metrics_need_researcher_or_admin(api: Api) -> None:
    creds = api.credentials
    assert api.client.get("/metrics").status_code == 401
    assert api.as_(creds.robot_token).get("/metrics").status_code == 403
    assert api.as_(creds.wizard_token).get("/metrics").status_code == 403
    for token in (creds.researcher_token, creds.admin_token):
        response = api.as_(token).get("/metrics")
        assert response.status_code == 200
        assert response.headers["content-type"].startswith("text/plain")


def test_metrics_count_turns_and_name_the_active_model(api: Api) -> None:
    scrape = api.admin.get
    before = scrape("/metrics").text
    observed_before = _metric(before, "ozmimic_turn_latency_seconds_count", step="observation")
    _, results = run_dialog(api.robot, api.wizard, "robot-1", end_at=4)
    after = scrape("/metrics").text
    observed = _metric(after, "ozmimic_turn_latency_seconds_count", step="observation")
    assert observed - observed_before == len(results)
    # Histogram buckets are cumulative: the +Inf bucket holds every observation.
    inf = _metric(after, "ozmimic_turn_latency_seconds_bucket", step="observation", le="+Inf")
    assert inf == observed
    active = api.admin.get("/api/v1/models").json()
    active_id = next(v["id"] for v in active if v["active"])
    assert _metric(after, "ozmimic_active_model_version") == active_id
    assert _metric(after, "ozmimic_loaded_model_version") == active_id
    route = "/api/v1/dialogs/{dialog_id}/observations"
    assert _metric(after, "ozmimic_http_requests_total", route=route, status="200") >= len(results)
    # Raw paths never become labels (bounded cardinality).
    assert 'route="/api/v1/dialogs/1/observations"' not in after


def test_request_id_is_echoed_or_made_and_unsafe_ids_are_replaced(api: Api) -> None:
    echoed = api.client.get("/health", headers={"X-Request-ID": "robot-7.turn-3"})
    assert echoed.headers["x-request-id"] == "robot-7.turn-3"
    made = api.client.get("/health")
    assert re.fullmatch(r"[0-9a-f]{32}", made.headers["x-request-id"])
    for unsafe in ("a b", "x" * 200, "<script>", "id\tinjection"):
        response = api.client.get("/health", headers={"X-Request-ID": unsafe})
        assert response.headers["x-request-id"] != unsafe
        assert re.fullmatch(r"[0-9a-f]{32}", response.headers["x-request-id"])
    # Errors carry the id too (the robot's report can be found in the logs).
    missing = api.client.get("/api/v1/domain", headers={"X-Request-ID": "lost-robot"})
    assert missing.status_code == 401 and missing.headers["x-request-id"] == "lost-robot"


def test_server_logs_are_json_lines_with_the_request_id(live_server: LiveServer) -> None:
    headers = {"Authorization": f"Bearer {live_server.robot_token}", "X-Request-ID": "rq-42"}
    response = httpx.get(f"{live_server.url}/api/v1/auth/me", headers=headers)
    assert response.status_code == 200 and response.headers["x-request-id"] == "rq-42"
    httpx.get(f"{live_server.url}/api/v1/dialogs/999999", headers=headers)
    live_server.stop()  # flush
    entries = []
    for line in live_server.log_path.read_text().splitlines():
        if line.startswith("{"):
            entries.append(json.loads(line))
    mine = [
        e for e in entries if e.get("request_id") == "rq-42" and e["logger"] == "ozmimic.access"
    ]
    assert [(e["route"], e["status"]) for e in mine] == [
        ("/api/v1/auth/me", 200),
        ("/api/v1/dialogs/{dialog_id}", 404),
    ]
    assert all(e["principal"] == "robot:robot-1" and e["duration_ms"] >= 0 for e in mine)
    assert {"ts", "level", "message", "method", "path"} <= set(mine[0])
