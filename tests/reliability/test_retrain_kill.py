"""A retrain process killed mid-way stores nothing; the active model keeps serving, and the
next retrain works (its lock died with the process)."""

from __future__ import annotations

import contextlib
import os
import signal
import threading
import time
from typing import Any

import httpx
import psutil
from tests.fixtures.live_server import LiveServer
from tests.reliability.fleet import Fleet


def _busy_child(server_pid: int, baseline: dict[int, float]) -> psutil.Process | None:
    """A child of the server that has burnt CPU since `baseline`: the retrain at work."""
    for child in psutil.Process(server_pid).children(recursive=True):
        try:
            spent = sum(child.cpu_times()[:2])
        except psutil.NoSuchProcess:
            continue
        if spent - baseline.get(child.pid, 0.0) > 0.3:
            return child
    return None


def _cpu(server_pid: int) -> dict[int, float]:
    spent = {}
    for child in psutil.Process(server_pid).children(recursive=True):
        with contextlib.suppress(psutil.NoSuchProcess):
            spent[child.pid] = sum(child.cpu_times()[:2])
    return spent


def test_killed_retrain_leaves_the_active_model_serving(live_server_factory: Any) -> None:
    server: LiveServer = live_server_factory(OZMIMIC_RETRAIN_EVERY_DIALOGS="0")
    admin = {"Authorization": f"Bearer {server.admin_token}"}
    fleet = Fleet(server.url, server.admin_token, robots=4, prefix="train")
    fleet.start(dialogs_per_robot=4)
    fleet.join()
    assert not fleet.errors, fleet.errors
    with httpx.Client(base_url=server.url, headers=admin, timeout=600) as http:
        active_before = http.get("/api/v1/models/active").json()["version"]["id"]
        versions_before = len(http.get("/api/v1/models").json())
        assert server.process is not None
        baseline = _cpu(server.process.pid)
        answer: dict[str, httpx.Response] = {}
        retrain = threading.Thread(
            target=lambda: answer.update(r=http.post("/api/v1/models/retrain", json={}))
        )
        retrain.start()
        victim = None
        deadline = time.monotonic() + 120
        while victim is None and retrain.is_alive() and time.monotonic() < deadline:
            victim = _busy_child(server.process.pid, baseline)
            time.sleep(0.02)
        assert victim is not None, "the retrain ended before it could be killed"
        os.kill(victim.pid, signal.SIGKILL)
        retrain.join(120)
        killed = answer["r"]
        assert killed.status_code == 409, killed.text
        assert "died" in killed.json()["message"]
        # Nothing stored, nothing switched, and turns are still served by the same model.
        assert len(http.get("/api/v1/models").json()) == versions_before
        assert http.get("/api/v1/models/active").json()["version"]["id"] == active_before
        assert server.process.poll() is None
        after = Fleet(server.url, server.admin_token, robots=2, prefix="after")
        after.start(dialogs_per_robot=1)
        after.join()
        assert not after.errors and len(after.finished) == 2
        detail = http.get(f"/api/v1/dialogs/{after.finished[0]}").json()
        assert {t["model_version_id"] for t in detail["turns"]} == {active_before}
        # The lock went with the dead process: the next retrain runs and stores a version.
        again = http.post("/api/v1/models/retrain", json={})
        assert again.status_code == 200, again.text
        assert len(http.get("/api/v1/models").json()) == versions_before + 1


def _retrain_process(server_pid: int, timeout: float = 60.0) -> psutil.Process:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        for child in psutil.Process(server_pid).children():
            with contextlib.suppress(psutil.NoSuchProcess):
                if "multiprocessing.spawn" in " ".join(child.cmdline()):
                    return child
        time.sleep(0.1)
    raise AssertionError("the server started no retrain process")


def _gone(process: psutil.Process) -> bool:
    try:
        return process.status() == psutil.STATUS_ZOMBIE
    except psutil.NoSuchProcess:
        return True


def test_the_retrain_process_leaves_when_its_server_is_killed(live_server_factory: Any) -> None:
    # The scheduler starts the retrain process once half of E dialogs have ended.
    server: LiveServer = live_server_factory(OZMIMIC_RETRAIN_EVERY_DIALOGS="2")
    fleet = Fleet(server.url, server.admin_token, robots=1, prefix="warm")
    fleet.start(dialogs_per_robot=1)
    fleet.join()
    assert not fleet.errors, fleet.errors
    assert server.process is not None
    child = _retrain_process(server.process.pid)
    server.kill()  # SIGKILL: the server's shutdown never runs
    deadline = time.monotonic() + 30
    while not _gone(child) and time.monotonic() < deadline:
        time.sleep(0.1)
    assert _gone(child), f"retrain process {child.pid} outlived its server"
