"""Fresh targets for authorisation checks: each request gets its own dialog, token, name."""

from __future__ import annotations

import itertools
from dataclasses import dataclass, field
from typing import Any

import httpx
from tests.fixtures.seeding import Credentials


@dataclass
class World:
    """Builds the state a request needs over the real API, as admin or the owning robot."""

    http: httpx.Client
    credentials: Credentials
    _names: itertools.count[int] = field(default_factory=itertools.count)

    def _as(self, token: str) -> dict[str, str]:
        return {"Authorization": f"Bearer {token}"}

    def _ok(self, response: httpx.Response) -> Any:
        assert response.status_code < 300, (response.request.url, response.text)
        return response.json() if response.content else None

    def name(self, prefix: str) -> str:
        return f"{prefix}{next(self._names)}"

    def open_dialog(self) -> int:
        """A dialog of robot-1 whose turn 1 is current and undecided."""
        robot = self._as(self.credentials.robot_token)
        created = self.http.post("/api/v1/dialogs", json={"robot": "robot-1"}, headers=robot)
        return int(self._ok(created)["id"])

    def supervised_dialog(self) -> int:
        """A supervised dialog of robot-1 whose turn 1 is current and undecided."""
        robot = self._as(self.credentials.robot_token)
        body = {"robot": "robot-1", "mode": "supervised"}
        created = self.http.post("/api/v1/dialogs", json=body, headers=robot)
        return int(self._ok(created)["id"])

    def decided_dialog(self) -> int:
        """A dialog of robot-1 whose turn 1 has its act (the robot may observe)."""
        dialog_id = self.open_dialog()
        self._ok(
            self.http.post(
                f"/api/v1/dialogs/{dialog_id}/decisions",
                json={"turn": 1, "action": "present"},
                headers=self._as(self.credentials.wizard_token),
            )
        )
        return dialog_id

    def observed_dialog(self) -> int:
        """A dialog of robot-1 with turn 1 decided and observed (turn 2 current)."""
        dialog_id = self.decided_dialog()
        self._ok(
            self.http.post(
                f"/api/v1/dialogs/{dialog_id}/observations",
                json={"turn": 1, "user_act": "affirm", "attention": True},
                headers=self._as(self.credentials.robot_token),
            )
        )
        return dialog_id

    def tagged_dialog(self, tag: str) -> int:
        dialog_id = self.observed_dialog()
        self._ok(
            self.http.post(
                f"/api/v1/review/dialogs/{dialog_id}/tags",
                json={"tag": tag},
                headers=self._as(self.credentials.admin_token),
            )
        )
        return dialog_id

    def token_id(self) -> int:
        created = self.http.post(
            "/api/v1/tokens",
            json={"name": self.name("spare-"), "role": "researcher"},
            headers=self._as(self.credentials.admin_token),
        )
        return int(self._ok(created)["id"])

    def user_id(self) -> int:
        """A fresh wizard account (admin), for role changes."""
        body = {"username": self.name("person-"), "password": "a-long-password", "role": "wizard"}
        created = self.http.post(
            "/api/v1/users", json=body, headers=self._as(self.credentials.admin_token)
        )
        return int(self._ok(created)["id"])

    def revoked_token(self) -> str:
        created = self._ok(
            self.http.post(
                "/api/v1/tokens",
                json={"name": "revoked", "role": "admin"},
                headers=self._as(self.credentials.admin_token),
            )
        )
        self._ok(
            self.http.delete(
                f"/api/v1/tokens/{created['id']}", headers=self._as(self.credentials.admin_token)
            )
        )
        return str(created["token"])
