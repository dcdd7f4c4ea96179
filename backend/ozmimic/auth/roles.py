"""The four roles. Admin may do everything; the others only what an endpoint names."""

from __future__ import annotations

from typing import Literal

Role = Literal["robot", "wizard", "researcher", "admin"]
PersonRole = Literal["wizard", "researcher", "admin"]
ROLES: tuple[Role, ...] = ("robot", "wizard", "researcher", "admin")
PERSON_ROLES: tuple[Role, ...] = ("wizard", "researcher", "admin")
