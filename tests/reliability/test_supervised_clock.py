"""The supervised clock is the server's and the database's: a server killed during the
countdown and started again still commits the proposal at its deadline, once; two server
processes on one PostgreSQL database commit each proposal exactly once."""

from __future__ import annotations

import json
import threading
import time
from collections import Counter
from datetime import datetime
from typing import Any

import httpx
import pytest
from tests.fixtures.live_server import LiveServer
from tests.fixtures.supervised import deadline_of
from tests.integration.retrain_helpers import record_dialogs, simulated_dialogs

DIALOGS = "/api/v1/dialogs"


def _train(server: LiveServer) -> None:
    """A learned policy on the server's database (recorded demonstrations, one retrain)."""
    record_dialogs(server.database_url, simulated_dialogs(12, seed=3))
    admin = {"Authorization": f"Bearer {server.admin_token}"}
    with httpx.Client(base_url=server.url, headers=admin, timeout=600) as http:
        response = http.post("/api/v1/models/retrain", json={"activate": True})
        assert response.status_code == 200, response.text
        version = response.json()["version"]
        if not version["active"]:
            assert http.post(f"/api/v1/models/{version['id']}/activate").status_code == 200


def _robot(server: LiveServer) -> httpx.Client:
    headers = {"Authorization": f"Bearer {server.robot_token}"}
    return httpx.Client(base_url=server.url, headers=headers, timeout=60)


def test_a_server_killed_during_the_countdown_commits_at_the_deadline_once(
    live_server_factory: Any, backend: str
) -> None:
    # Longer than a restart takes on a quiet machine: the commit is the restarted server's.
    countdown = 30.0
    server: LiveServer = live_server_factory(
        backend, OZMIMIC_SUPERVISED_COUNTDOWN_SECONDS=str(countdown)
    )
    _train(server)
    with _robot(server) as robot:
        created = robot.post(DIALOGS, json={"robot": "robot-1", "mode": "supervised"})
        assert created.status_code == 201, created.text
        dialog = created.json()
    pending = dialog["pending"]
    assert pending["waiting_for"] == "deadline", pending
    deadline = deadline_of(pending)
    server.kill()
    server.start()
    serving = time.time()
    # On a loaded machine the restart may outlast the countdown: then the proposal is
    # committed as soon as the server is back, still once and never before its deadline.
    expected = max(deadline, serving)
    with _robot(server) as robot:
        url = f"{DIALOGS}/{dialog['id']}"
        act = None
        while act is None and time.time() < expected + 30:
            polled = robot.get(f"{url}/next-action", params={"wait": 30})
            assert polled.status_code in (200, 204), polled.text
            act = polled.json() if polled.status_code == 200 else None
        arrived = time.time()
        assert act is not None and act["source"] == "policy"
        assert act["action"] == pending["action"]
        assert deadline - 0.01 <= arrived < expected + 2.0
        turns = robot.get(url).json()["turns"]
    assert len(turns) == 1 and turns[0]["provenance"] == "deadline"
    decided = datetime.fromisoformat(turns[0]["decided_at"]).timestamp()
    assert deadline <= decided < expected + 1.0  # not early, and no second commit later
    assert turns[0]["label"] is None


def _listen(server: LiveServer, seen: list[dict[str, Any]], stop: threading.Event) -> None:
    headers = {"Authorization": f"Bearer {server.admin_token}"}
    with (
        httpx.Client(base_url=server.url, headers=headers, timeout=None) as http,
        http.stream("GET", "/api/v1/events") as stream,
    ):
        for line in stream.iter_lines():
            if line.startswith("data:"):
                seen.append(json.loads(line[5:]))
            if stop.is_set():
                return


@pytest.mark.postgres
def test_two_servers_on_one_postgres_commit_each_proposal_exactly_once(
    live_server_factory: Any, tmp_path: Any
) -> None:
    countdown = 2.0
    first: LiveServer = live_server_factory(
        "postgres", OZMIMIC_SUPERVISED_COUNTDOWN_SECONDS=str(countdown)
    )
    _train(first)
    second = LiveServer(
        first.database_url,
        first.credentials,
        tmp_path / "second-server.log",
        extra_env=dict(first.extra_env),
    )
    second.start()
    try:
        seen: list[dict[str, Any]] = []
        stop = threading.Event()
        listener = threading.Thread(target=_listen, args=(first, seen, stop), daemon=True)
        listener.start()
        time.sleep(1.0)  # subscribed
        servers = (first, second)
        opened: list[dict[str, Any]] = []
        for index in range(8):
            with _robot(servers[index % 2]) as robot:
                created = robot.post(DIALOGS, json={"robot": "robot-1", "mode": "supervised"})
                assert created.status_code == 201, created.text
                opened.append(created.json())
        for index, dialog in enumerate(opened):
            # Each robot polls the other server than the one that opened its dialog.
            with _robot(servers[(index + 1) % 2]) as robot:
                polled = robot.get(f"{DIALOGS}/{dialog['id']}/next-action", params={"wait": 20})
                assert polled.status_code == 200, polled.text
                assert polled.json()["source"] == "policy"
        time.sleep(countdown + 1.0)  # a late second commit would have happened by now
        stop.set()
        ids = {d["id"] for d in opened}
        decisions = Counter(
            e["dialog_id"] for e in seen if e["type"] == "decision" and e["dialog_id"] in ids
        )
        assert decisions == dict.fromkeys(ids, 1), decisions
        with _robot(first) as robot:
            for dialog in opened:
                turn = robot.get(f"{DIALOGS}/{dialog['id']}").json()["turns"][0]
                assert turn["provenance"] == "deadline"
                decided = datetime.fromisoformat(turn["decided_at"]).timestamp()
                assert deadline_of(dialog["pending"]) <= decided
    finally:
        second.stop()
