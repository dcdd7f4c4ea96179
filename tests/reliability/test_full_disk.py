"""A disk that fills up (RLIMIT_FSIZE: the server process may not grow any file past a
size) gives a clear 507, never a half-written turn; freed, the same retry succeeds."""

from __future__ import annotations

import os
import resource
import signal
import sqlite3
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import httpx
from tests.fixtures.database import sqlite_database
from tests.fixtures.live_server import START_TIMEOUT_SECONDS, LiveServer
from tests.fixtures.seeding import ADMIN_PASSWORD, seed_accounts
from tests.reliability.tables import turn_counts

# Room for a few dozen turns in the write-ahead log before "the disk is full".
HEADROOM_BYTES = 192 * 1024


@dataclass
class SizeLimitedServer(LiveServer):
    """A LiveServer whose process cannot write a file larger than ``max_file_bytes``."""

    max_file_bytes: int = 0

    def _limit(self) -> None:
        # Ignored SIGXFSZ survives exec: the write then fails with EFBIG, like a full disk.
        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
        resource.setrlimit(resource.RLIMIT_FSIZE, (self.max_file_bytes, self.max_file_bytes))

    def start(self) -> None:
        env = {
            **os.environ,
            "OZMIMIC_DATABASE_URL": self.database_url,
            "OZMIMIC_ADMIN_PASSWORD": ADMIN_PASSWORD,
            "OZMIMIC_ENV": "test",
            "OZMIMIC_SECRET_KEY": "live-server-secret-0123456789",
            "OZMIMIC_LOG_LEVEL": "ERROR",
            "OZMIMIC_RETRAIN_EVERY_DIALOGS": "0",
            **self.extra_env,
        }
        with self.log_path.open("ab") as log:
            self.process = subprocess.Popen(
                [sys.executable, "-m", "ozmimic", "serve", "--port", str(self.port)],
                env=env,
                stdout=log,
                stderr=subprocess.STDOUT,
                preexec_fn=self._limit if self.max_file_bytes else None,
            )
        deadline = time.monotonic() + START_TIMEOUT_SECONDS
        while time.monotonic() < deadline:
            assert self.process.poll() is None, self.log_path.read_text()
            try:
                if httpx.get(f"{self.url}/health", timeout=1.0).status_code == 200:
                    return
            except httpx.HTTPError:
                pass
            time.sleep(0.05)
        self.kill()
        raise RuntimeError(f"server did not start:\n{self.log_path.read_text()}")


def test_full_disk_is_a_clear_507_and_never_a_partial_turn(tmp_path: Path) -> None:
    with sqlite_database(tmp_path) as url:
        credentials = seed_accounts(url)
        database = Path(url.removeprefix("sqlite:///"))
        limit = database.stat().st_size + HEADROOM_BYTES
        server = SizeLimitedServer(url, credentials, tmp_path / "server.log", max_file_bytes=limit)
        server.start()
        robot = {"Authorization": f"Bearer {credentials.robot_token}"}
        wizard = {"Authorization": f"Bearer {credentials.wizard_token}"}
        acknowledged: list[tuple[int, int]] = []
        refused = None
        with httpx.Client(base_url=server.url, timeout=30) as http:
            for _ in range(200):
                opened = http.post("/api/v1/dialogs", json={"robot": "robot-1"}, headers=robot)
                if opened.status_code != 201:
                    refused = ("open", opened, None)
                    break
                dialog_id = opened.json()["id"]
                for turn in range(1, 30):
                    decided = http.post(
                        f"/api/v1/dialogs/{dialog_id}/decisions",
                        json={"turn": turn, "action": "present", "speech_act": "x" * 400},
                        headers=wizard,
                    )
                    if decided.status_code != 200:
                        refused = ("decision", decided, None)
                        break
                    key = {"Idempotency-Key": f"{dialog_id}-{turn}"}
                    body = {"turn": turn, "user_act": "silence"}
                    observed = http.post(
                        f"/api/v1/dialogs/{dialog_id}/observations",
                        json=body,
                        headers={**robot, **key},
                    )
                    if observed.status_code != 200:
                        refused = ("observation", observed, (dialog_id, turn, body, key))
                        break
                    acknowledged.append((dialog_id, turn))
                if refused:
                    break
        assert refused is not None, "the size limit never bit"
        step, response, retry = refused
        assert response.status_code == 507, (step, response.status_code, response.text)
        error = response.json()
        assert error["error"] == "insufficient_storage" and "disk full" in error["message"]
        assert acknowledged, "nothing was written before the disk filled"
        server.stop()

        # Not corrupted, nothing acknowledged lost, nothing half-written.
        with sqlite3.connect(database) as connection:
            assert connection.execute("PRAGMA integrity_check").fetchone() == ("ok",)
        stored = turn_counts(url)
        for dialog_id, turn in acknowledged:
            assert turn in stored[dialog_id]
        with sqlite3.connect(database) as connection:
            half = connection.execute(
                "SELECT COUNT(*) FROM turns WHERE observation IS NOT NULL AND "
                "(belief_state IS NULL OR marginals IS NULL OR observed_at IS NULL)"
            ).fetchone()
        assert half == (0,)

        # Space freed: the robot's retry of the refused request (same key) now succeeds.
        server.max_file_bytes = 0
        server.start()
        if retry is not None:
            dialog_id, turn, body, key = retry
            again = httpx.post(
                f"{server.url}/api/v1/dialogs/{dialog_id}/observations",
                json=body,
                headers={**robot, **key},
                timeout=30,
            )
            assert again.status_code == 200, again.text
            assert again.json()["next_turn"] == turn + 1
        server.stop()
