"""Against a real server process: long-poll wake-up, live events, restarts, other processes."""

from __future__ import annotations

import json
import signal
import threading
import time
from concurrent.futures import ThreadPoolExecutor
from typing import Any

import httpx
import pytest
from tests.fixtures.live_server import LiveServer
from typer.testing import CliRunner

from ozmimic.cli import app as cli_app
from ozmimic.client import RobotClient, WizardClient


def _headers(token: str) -> dict[str, str]:
    return {"Authorization": f"Bearer {token}"}


def test_long_poll_wakes_promptly_when_the_wizard_decides(shared_live_server: LiveServer) -> None:
    live_server = shared_live_server
    creds = live_server.credentials
    robot = RobotClient(live_server.url, creds.robot_token)
    wizard = WizardClient(live_server.url, creds.wizard_token)
    dialog = robot.open_dialog(creds.robot_name)
    woke: dict[str, Any] = {}

    def poll() -> None:
        started = time.perf_counter()
        woke["action"] = robot.next_action(dialog.id, wait=10)
        woke["at"] = time.perf_counter()
        woke["waited"] = woke["at"] - started

    poller = threading.Thread(target=poll)
    poller.start()
    time.sleep(0.5)  # the robot is now parked in the long-poll
    decided_at = time.perf_counter()
    wizard.decide(dialog.id, 1, "present")
    poller.join(5)
    assert woke["action"] is not None and woke["action"].action == "present"
    assert woke["waited"] >= 0.45  # it really waited for the decision
    assert woke["at"] - decided_at < 1.0  # and woke right after it (the bench measures ms)


def test_long_poll_times_out_with_204(shared_live_server: LiveServer) -> None:
    live_server = shared_live_server
    creds = live_server.credentials
    robot = RobotClient(live_server.url, creds.robot_token)
    dialog = robot.open_dialog(creds.robot_name)
    started = time.perf_counter()
    assert robot.next_action(dialog.id, wait=0.5) is None
    assert 0.45 <= time.perf_counter() - started < 3.0


def _read_events(
    url: str, token: str, count: int, last_event_id: str | None = None, **params: Any
) -> list[dict[str, Any]]:
    headers = _headers(token)
    if last_event_id:
        headers["Last-Event-ID"] = last_event_id
    events: list[dict[str, Any]] = []
    with httpx.stream(
        "GET", f"{url}/api/v1/events", headers=headers, params=params, timeout=10
    ) as response:
        assert response.status_code == 200
        assert response.headers["content-type"].startswith("text/event-stream")
        current_id = None
        for line in response.iter_lines():
            if line.startswith("id:"):
                current_id = line[3:].strip()
            elif line.startswith("data:"):
                event = json.loads(line[5:].strip())
                assert event["id"] == current_id
                events.append(event)
                if len(events) >= count:
                    break
    return events


def test_event_stream_sends_typed_events_with_ids_and_replays_after_last_event_id(
    shared_live_server: LiveServer,
) -> None:
    live_server = shared_live_server
    creds = live_server.credentials
    robot = RobotClient(live_server.url, creds.robot_token)
    wizard = WizardClient(live_server.url, creds.wizard_token)
    received: list[dict[str, Any]] = []
    listener = threading.Thread(
        target=lambda: received.extend(_read_events(live_server.url, creds.wizard_token, 5))
    )
    listener.start()
    time.sleep(0.5)
    dialog = robot.open_dialog(creds.robot_name)
    wizard.decide(dialog.id, 1, "present")
    robot.observe(dialog.id, 1, user_act="silence", attention=True)
    listener.join(10)
    types = [e["type"] for e in received]
    assert types == ["dialog.opened", "suggestion", "decision", "observation", "suggestion"]
    assert all(e["dialog_id"] == dialog.id for e in received)
    assert [e["turn"] for e in received] == [1, 1, 1, 1, 2]
    assert received[2]["payload"]["action"] == "present"
    assert "g_more" in received[3]["payload"]["belief"]
    # A console reconnecting after the second event gets the rest from the buffer.
    replayed = _read_events(live_server.url, creds.wizard_token, 3, last_event_id=received[1]["id"])
    assert [e["id"] for e in replayed] == [e["id"] for e in received[2:]]
    # The stream can be narrowed to one dialog.
    other = robot.open_dialog(creds.robot_name)
    filtered = _read_events(
        live_server.url,
        creds.wizard_token,
        1,
        last_event_id=received[0]["id"],
        dialog_id=other.id,
    )
    assert filtered[0]["dialog_id"] == other.id and filtered[0]["type"] == "dialog.opened"


@pytest.mark.slow
def test_retry_after_a_kill_gets_the_original_answer_and_the_dialog_continues(
    live_server: LiveServer,
) -> None:
    creds = live_server.credentials
    headers = _headers(creds.robot_token)
    with httpx.Client(base_url=live_server.url, timeout=10) as http:
        dialog = http.post("/api/v1/dialogs", json={"robot": creds.robot_name}, headers=headers)
        dialog_id = dialog.json()["id"]
        http.post(
            f"/api/v1/dialogs/{dialog_id}/decisions",
            json={"turn": 1, "action": "offer_more"},
            headers=_headers(creds.wizard_token),
        )
        key = {**headers, "Idempotency-Key": "turn-1-after-crash"}
        body = {"turn": 1, "user_act": "affirm", "attention": 0.9}
        first = http.post(f"/api/v1/dialogs/{dialog_id}/observations", json=body, headers=key)
        assert first.status_code == 200
        live_server.kill()
        live_server.start()
        retry = http.post(f"/api/v1/dialogs/{dialog_id}/observations", json=body, headers=key)
        assert retry.status_code == 200 and retry.json() == first.json()
        detail = http.get(f"/api/v1/dialogs/{dialog_id}", headers=headers).json()
        assert [t["turn"] for t in detail["turns"]] == [1, 2]
        assert detail["turn"] == 2


@pytest.mark.slow
def test_a_stop_answers_parked_long_polls_at_once_and_loses_nothing(
    live_server: LiveServer,
) -> None:
    """SIGTERM with a robot parked in a 30 s long-poll: the poll is answered 503 with
    Retry-After at once and the process stops (uvicorn alone waited out the poll); after
    the restart the dialog is where it was and the robot gets the wizard's act."""
    creds = live_server.credentials
    robot = RobotClient(live_server.url, creds.robot_token)
    dialog = robot.open_dialog(creds.robot_name)
    answers: list[httpx.Response] = []

    def park() -> None:
        url = f"{live_server.url}/api/v1/dialogs/{dialog.id}/next-action"
        headers = _headers(creds.robot_token)
        answers.append(httpx.get(url, params={"wait": 30}, headers=headers, timeout=60))

    poller = threading.Thread(target=park)
    poller.start()
    time.sleep(0.5)  # parked
    process = live_server.process
    assert process is not None
    process.send_signal(signal.SIGTERM)
    process.wait(15)  # raises if the stop waited for the poll's 30 s
    poller.join(5)
    assert len(answers) == 1
    answer = answers[0]
    assert answer.status_code == 503 and answer.headers["retry-after"] == "1"
    assert answer.json()["error"] == "unavailable"
    assert "shutting down" in answer.json()["message"]
    live_server.stop()
    live_server.start()
    assert robot.next_action(dialog.id) is None  # still undecided: nothing was lost or made up
    WizardClient(live_server.url, creds.wizard_token).decide(dialog.id, 1, "present")
    action = robot.next_action(dialog.id, wait=5)
    assert action is not None and (action.turn, action.action) == (1, "present")


def test_a_version_activated_by_another_process_is_used_on_the_next_turn(
    shared_live_server: LiveServer, monkeypatch: pytest.MonkeyPatch
) -> None:
    live_server = shared_live_server
    creds = live_server.credentials
    admin = _headers(creds.admin_token)
    with httpx.Client(base_url=live_server.url, timeout=10) as http:
        exported = http.get("/api/v1/models/1/export", headers=admin)
        assert exported.status_code == 200
        # A second version, stored and activated from the CLI (another process).
        monkeypatch.setenv("OZMIMIC_DATABASE_URL", live_server.database_url)
        from ozmimic.db import make_engine, make_sessionmaker
        from ozmimic.orm import ModelVersion

        engine = make_engine(live_server.database_url)
        with make_sessionmaker(engine).begin() as session:
            session.add(
                ModelVersion(
                    domain="museum",
                    source="import",
                    theta=exported.json()["theta"],
                    metrics={},
                    n_dialogs=0,
                    created_by="test",
                )
            )
        engine.dispose()
        result = CliRunner().invoke(cli_app, ["model", "activate", "2"])
        assert result.exit_code == 0, result.output
        active = http.get("/api/v1/models/active", headers=admin).json()
        assert active["version"]["id"] == 2
        dialog = http.post(
            "/api/v1/dialogs", json={"robot": creds.robot_name}, headers=_headers(creds.robot_token)
        ).json()
        assert dialog["model_version_id"] == 2


def test_simultaneous_retries_with_one_key_all_get_the_original_answer(
    live_server_factory: Any, backend: str
) -> None:
    """A robot whose first request timed out may retry while the first is still running:
    every copy waits for the first and answers what it stored; the turn is stored once."""
    server = live_server_factory(backend)
    creds = server.credentials
    robot, wizard = _headers(creds.robot_token), _headers(creds.wizard_token)
    with httpx.Client(base_url=server.url, timeout=30) as client:
        dialog = client.post("/api/v1/dialogs", json={"robot": creds.robot_name}, headers=robot)
        url = f"/api/v1/dialogs/{dialog.json()['id']}"
        decided = client.post(
            f"{url}/decisions", json={"turn": 1, "action": "present"}, headers=wizard
        )
        assert decided.status_code == 200, decided.text
    copies = 8
    barrier = threading.Barrier(copies)
    body = {"turn": 1, "user_act": [{"act": "silence", "p": 0.7}, {"act": "affirm", "p": 0.3}]}

    def send(_: int) -> httpx.Response:
        with httpx.Client(base_url=server.url, timeout=30) as client:
            barrier.wait()
            return client.post(
                f"{url}/observations", json=body, headers={**robot, "Idempotency-Key": "k-1"}
            )

    with ThreadPoolExecutor(copies) as pool:
        answers = list(pool.map(send, range(copies)))
    assert [a.status_code for a in answers] == [200] * copies, [a.text for a in answers]
    assert all(a.json() == answers[0].json() for a in answers)
    with httpx.Client(base_url=server.url, timeout=30) as client:
        stored = client.get(url, headers=wizard).json()
    assert stored["turn"] == 2
    assert [t["turn"] for t in stored["turns"]] == [1, 2]
