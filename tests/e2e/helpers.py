"""What the e2e tests drive besides the browser: a robot and a wizard over REST."""

from __future__ import annotations

import threading
import time
import uuid
from dataclasses import dataclass, field
from typing import Any

import httpx


@dataclass
class Rest:
    """A bearer-token REST client on a running server."""

    base_url: str
    token: str
    timeout: float = 30.0

    def request(self, method: str, path: str, **kwargs: Any) -> httpx.Response:
        headers = {"Authorization": f"Bearer {self.token}", **kwargs.pop("headers", {})}
        return httpx.request(
            method, f"{self.base_url}{path}", headers=headers, timeout=self.timeout, **kwargs
        )

    def ok(self, method: str, path: str, **kwargs: Any) -> Any:
        response = self.request(method, path, **kwargs)
        status = response.status_code
        assert status < 300, f"{method} {path}: {status} {response.text}"
        return response.json() if response.content else None


@dataclass
class Robot(Rest):
    """A test robot: opens dialogs, long-polls for its next act, reports observations."""

    name: str = "robot-1"

    def open_dialog(self, mode: str = "wizard", **extra: Any) -> dict[str, Any]:
        body = {"robot": self.name, "mode": mode, **extra}
        return self.ok("POST", "/api/v1/dialogs", json=body)  # type: ignore[no-any-return]

    def next_action(self, dialog_id: int, wait: float = 10.0) -> dict[str, Any] | None:
        response = self.request(
            "GET", f"/api/v1/dialogs/{dialog_id}/next-action", params={"wait": wait}
        )
        if response.status_code == 204:
            return None
        assert response.status_code == 200, response.text
        return response.json()  # type: ignore[no-any-return]

    def observe(self, dialog_id: int, turn: int, **observation: Any) -> dict[str, Any]:
        return self.ok(  # type: ignore[no-any-return]
            "POST",
            f"/api/v1/dialogs/{dialog_id}/observations",
            json={"turn": turn, **observation},
            headers={"Idempotency-Key": str(uuid.uuid4())},
        )


@dataclass
class LongPoll:
    """A robot's long-poll for the next act, running in a thread while the browser acts."""

    robot: Robot
    dialog_id: int
    wait: float = 20.0
    result: dict[str, Any] | None = None
    received_at: float | None = None  # Unix time the act reached the robot
    error: BaseException | None = None
    _thread: threading.Thread = field(init=False)

    def __post_init__(self) -> None:
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    def _run(self) -> None:
        deadline = time.monotonic() + self.wait
        try:
            while self.result is None and time.monotonic() < deadline:
                try:
                    self.result = self.robot.next_action(self.dialog_id, wait=5)
                    if self.result is not None:
                        self.received_at = time.time()
                except httpx.TransportError:
                    time.sleep(0.2)  # the server is restarting; a robot just retries
        except BaseException as error:
            self.error = error

    def join(self) -> dict[str, Any] | None:
        self._thread.join(self.wait + 10)
        if self.error:
            raise self.error
        return self.result


def teach(robot: Robot, wizard: Rest, dialogs: int, script: list[str]) -> None:
    """Record `dialogs` finished dialogs in which the wizard follows `script` turn by turn."""
    for _ in range(dialogs):
        dialog = robot.open_dialog()
        for turn, act in enumerate(script, start=1):
            wizard.ok(
                "POST",
                f"/api/v1/dialogs/{dialog['id']}/decisions",
                json={"turn": turn, "action": act},
                headers={"Idempotency-Key": str(uuid.uuid4())},
            )
            robot.observe(dialog["id"], turn, user_act="silence", attention=True)
        detail = wizard.ok("GET", f"/api/v1/dialogs/{dialog['id']}")
        if detail["status"] != "ended":
            wizard.ok("POST", f"/api/v1/dialogs/{dialog['id']}/end", json={})
