"""Who is calling: a logged-in person (cookie or personal token) or a robot/script token."""

from __future__ import annotations

from dataclasses import dataclass

from ozmimic.auth.roles import Role


@dataclass(frozen=True)
class Principal:
    """The authenticated caller of one request."""

    kind: str  # "user" | "token"
    id: int
    name: str
    role: Role
    robot: str | None = None
    via: str = "bearer"  # "bearer" | "cookie"
    # The person behind it: the logged-in user, or a person's token's owner (None: a robot).
    user_id: int | None = None

    @property
    def scope(self) -> str:
        """A stable identity for idempotency keys (a key is unique per caller)."""
        return f"{self.kind}:{self.id}"

    @property
    def label(self) -> str:
        return f"{self.role}:{self.name}"

    def may_act_for_robot(self, robot: str) -> bool:
        if self.role == "admin":
            return True
        return self.role == "robot" and self.robot == robot
