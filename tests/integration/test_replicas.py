"""Two real server processes (uvicorn) on one PostgreSQL database, as docker-compose runs them."""

from __future__ import annotations

import json
import threading
import time
from collections.abc import Iterator
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from datetime import datetime
from pathlib import Path
from typing import Any

import httpx
import pytest
from tests.fixtures.database import postgres_database
from tests.fixtures.live_server import LiveServer
from tests.fixtures.seeding import seed_accounts
from tests.integration.helpers import run_dialog

pytestmark = pytest.mark.postgres

E = 3


@dataclass
class EventStream:
    """An SSE client of one replica, collecting events (with arrival times) in a thread."""

    url: str
    token: str
    events: list[tuple[float, dict[str, Any]]] = field(default_factory=list)
    connected: threading.Event = field(default_factory=threading.Event)
    _stop: threading.Event = field(default_factory=threading.Event)

    def start(self) -> EventStream:
        threading.Thread(target=self._read, daemon=True).start()
        assert self.connected.wait(10), "SSE stream did not connect"
        return self

    def _read(self) -> None:
        headers = {"Authorization": f"Bearer {self.token}"}
        timeout = httpx.Timeout(5.0, read=None)
        with httpx.stream(
            "GET", f"{self.url}/api/v1/events", headers=headers, timeout=timeout
        ) as r:
            self.connected.set()
            for line in r.iter_lines():
                if self._stop.is_set():
                    return
                if line.startswith("data:"):
                    self.events.append((time.time(), json.loads(line[5:])))

    def stop(self) -> None:
        self._stop.set()

    def of_type(self, kind: str) -> list[dict[str, Any]]:
        return [e for _, e in self.events if e["type"] == kind]

    def wait_for(self, predicate: Any, timeout: float = 10.0) -> bool:
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            if predicate(self):
                return True
            time.sleep(0.05)
        return bool(predicate(self))


@pytest.fixture
def replicas(tmp_path: Path) -> Iterator[tuple[LiveServer, LiveServer]]:
    with postgres_database() as url:
        credentials = seed_accounts(url)
        env = {
            "OZMIMIC_RETRAIN_EVERY_DIALOGS": str(E),
            "OZMIMIC_RETRAIN_CHECK_SECONDS": "0.2",
            "OZMIMIC_RETRAIN_HOLDOUT_EVERY": "2",
            "OZMIMIC_LOG_FORMAT": "text",
        }
        servers = [
            LiveServer(url, credentials, tmp_path / f"replica-{i}.log", extra_env=env)
            for i in (1, 2)
        ]
        try:
            # Start both at once: each start waits for its server's /health.
            with ThreadPoolExecutor(len(servers)) as pool:
                for started in [pool.submit(server.start) for server in servers]:
                    started.result()  # re-raises a replica's start-up failure
            yield servers[0], servers[1]
        finally:
            for server in servers:
                server.stop()


def client(server: LiveServer, token: str) -> httpx.Client:
    return httpx.Client(
        base_url=server.url, headers={"Authorization": f"Bearer {token}"}, timeout=30
    )


def test_two_replicas_share_dialogs_and_events(replicas: tuple[LiveServer, LiveServer]) -> None:
    a, b = replicas
    creds = a.credentials
    streams = [EventStream(s.url, creds.wizard_token).start() for s in (a, b)]
    # The robot talks to replica a, the wizard to replica b: any replica serves any dialog.
    with client(a, creds.robot_token) as robot, client(b, creds.wizard_token) as wizard:
        dialog_id, results = run_dialog(robot, wizard, creds.robot_name)
        # A robot long-polling on a wakes as soon as the wizard's decision is stored
        # through b (without the relay it would wait for a's once-a-second recheck).
        opened = robot.post("/api/v1/dialogs", json={"robot": creds.robot_name}).json()
        delays = []
        for turn in range(1, 5):
            decided: list[float] = []

            def decide(turn: int = turn, decided: list[float] = decided) -> None:
                answer = wizard.post(
                    f"/api/v1/dialogs/{opened['id']}/decisions",
                    json={"turn": turn, "action": "present"},
                )
                assert answer.status_code == 200
                decided.append(time.monotonic())

            timer = threading.Timer(0.2, decide)
            timer.start()
            polled = robot.get(f"/api/v1/dialogs/{opened['id']}/next-action", params={"wait": 10})
            returned = time.monotonic()
            timer.join()
            assert polled.status_code == 200 and polled.json()["turn"] == turn
            delays.append(returned - decided[0])
            observed = robot.post(
                f"/api/v1/dialogs/{opened['id']}/observations",
                json={"turn": turn, "user_act": "silence"},
                headers={"Idempotency-Key": f"replica-{opened['id']}-{turn}"},
            )
            assert observed.status_code == 200
        assert max(delays) < 0.5, f"long-polls woke {delays} s after the decision"
        detail = wizard.get(f"/api/v1/dialogs/{dialog_id}").json()
    assert detail["status"] == "ended" and len(detail["turns"]) == len(results)
    for stream in streams:
        assert stream.wait_for(
            lambda s: any(e["dialog_id"] == dialog_id for e in s.of_type("dialog.ended"))
        ), "a replica's SSE client missed the dialog's end"
        kinds = {e["type"] for _, e in stream.events if e["dialog_id"] == dialog_id}
        assert {"dialog.opened", "decision", "observation", "dialog.ended"} <= kinds
        observed = [e["turn"] for e in stream.of_type("observation") if e["dialog_id"] == dialog_id]
        assert observed == list(range(1, len(results) + 1)), "events lost or duplicated"
        stream.stop()


def test_with_both_running_exactly_one_retrains_both_switch_and_roll_back(
    replicas: tuple[LiveServer, LiveServer],
) -> None:
    a, b = replicas
    creds = a.credentials
    streams = {s.url: EventStream(s.url, creds.wizard_token).start() for s in (a, b)}
    for i in range(E):
        server = (a, b)[i % 2]
        with client(server, creds.robot_token) as robot, client(server, creds.wizard_token) as w:
            run_dialog(robot, w, creds.robot_name)
    with client(a, creds.admin_token) as admin_a, client(b, creds.admin_token) as admin_b:

        def retrained() -> list[dict[str, Any]]:
            return [v for v in admin_a.get("/api/v1/models").json() if v["source"] == "retrain"]

        deadline = time.monotonic() + 120
        while not retrained() and time.monotonic() < deadline:
            time.sleep(0.2)
        time.sleep(2.0)  # ten more checks by each scheduler: nobody retrains the same E again
        versions = retrained()
        assert len(versions) == 1, versions
        version = versions[0]
        assert version["trigger"] == f"dialogs:{E}" and version["active"]
        created = datetime.fromisoformat(version["created_at"]).timestamp()
        for admin in (admin_a, admin_b):
            assert admin.get("/api/v1/models/active").json()["version"]["id"] == version["id"]
        for stream in streams.values():
            assert stream.wait_for(lambda s: s.of_type("model.activated"), timeout=5)
            arrivals = [t for t, e in stream.events if e["type"] == "model.activated"]
            announced = stream.of_type("model.activated")
            assert [e["payload"]["version_id"] for e in announced] == [version["id"]]
            assert arrivals[0] - created < 1.0 + 0.2, "a replica switched later than 1 s"
            stream.stop()
        # New dialogs on either replica are served by the new version.
        for server in (a, b):
            with client(server, creds.robot_token) as robot:
                opened = robot.post("/api/v1/dialogs", json={"robot": creds.robot_name}).json()
                assert opened["model_version_id"] == version["id"]
                assert opened["suggestion"] is not None
        # Rollback through a: b announces it within a second, exactly once.
        stream_b = EventStream(b.url, creds.wizard_token).start()
        started = time.monotonic()
        assert admin_a.post("/api/v1/models/1/activate").status_code == 200
        assert stream_b.wait_for(
            lambda s: any(e["payload"]["version_id"] == 1 for e in s.of_type("model.activated")),
            timeout=1.0,
        ), "replica b did not announce the rollback within a second"
        assert time.monotonic() - started < 1.0
        assert admin_b.get("/api/v1/models/active").json()["version"]["id"] == 1
        time.sleep(1.0)
        assert len(stream_b.of_type("model.activated")) == 1, "announced more than once"
        stream_b.stop()
