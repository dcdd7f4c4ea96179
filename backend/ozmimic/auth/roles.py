"""The four roles. Admin may do everything; the others only what an endpoint names."""

from __future__ import annotations

from typing import Literal

Role = Literal["robot", "wizard", "researcher", "admin"]
PersonRole = Literal["wizard", "researcher", "admin"]
ROLES: tuple[Role, ...] = ("robot", "wizard", "researcher", "admin")
PERSON_ROLES: tuple[Role, ...] = ("wizard", "researcher", "admin")


def covers(holder: str, role: str) -> bool:
    """Whether a person with role ``holder`` may hold a token of role ``role``.

    Wizard and researcher are not ranked (each may do things the other may not), so only
    admin covers a role other than its own; robot roles belong to robots, never to people.
    """
    if role not in PERSON_ROLES or holder not in PERSON_ROLES:
        return False
    return holder == role or holder == "admin"
