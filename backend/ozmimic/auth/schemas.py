"""Request and response bodies of the auth area."""

from __future__ import annotations

from datetime import datetime
from typing import Any

from pydantic import BaseModel, ConfigDict, Field

from ozmimic.auth.roles import PersonRole, Role

USERNAME_PATTERN = r"^[A-Za-z0-9_.@-]{1,64}$"


class LoginRequest(BaseModel):
    model_config = ConfigDict(extra="forbid")
    username: str = Field(min_length=1, max_length=64)
    password: str = Field(min_length=1, max_length=256)


class MeResponse(BaseModel):
    kind: str = Field(description="'user' for people, 'token' for robots and scripts")
    name: str
    role: Role
    robot: str | None = None


class LoginResponse(BaseModel):
    user: MeResponse
    csrf_token: str = Field(description="Send it back as the X-CSRF-Token header")


class TokenCreate(BaseModel):
    model_config = ConfigDict(extra="forbid")
    name: str = Field(min_length=1, max_length=128)
    role: Role
    robot: str | None = Field(
        default=None,
        min_length=1,
        max_length=128,
        description="Required for role robot: the only robot whose dialogs it may act on",
    )
    user: str | None = Field(
        default=None,
        pattern=USERNAME_PATTERN,
        description=(
            "Not for robot tokens: the person it belongs to and acts for (default: you). "
            "Their role must cover the token's; it is revoked when they are disabled, "
            "deleted or lose that role"
        ),
    )


class TokenInfo(BaseModel):
    id: int
    name: str
    role: Role
    robot: str | None
    owner: str = Field(description="Whom it belongs to: user:<username> or robot:<robot>")
    user_id: int | None = Field(description="The owning person's id (null: a robot's token)")
    created_by: str | None = Field(description="Who made it (null: made before this was kept)")
    prefix: str
    created_at: datetime
    last_used_at: datetime | None
    revoked_at: datetime | None

    @classmethod
    def of(cls, token: Any, owner: str) -> TokenInfo:
        return cls(
            id=token.id,
            name=token.name,
            role=token.role,
            robot=token.robot,
            owner=owner,
            user_id=token.user_id,
            created_by=token.created_by,
            prefix=token.prefix,
            created_at=token.created_at,
            last_used_at=token.last_used_at,
            revoked_at=token.revoked_at,
        )


class TokenCreated(TokenInfo):
    token: str = Field(description="Shown once; only its sha256 is stored")


class UserCreate(BaseModel):
    model_config = ConfigDict(extra="forbid")
    username: str = Field(pattern=USERNAME_PATTERN)
    password: str = Field(min_length=8, max_length=256)
    role: PersonRole = Field(description="People are wizards, researchers or admins")


class UserUpdate(BaseModel):
    model_config = ConfigDict(extra="forbid")
    role: PersonRole | None = Field(default=None, description="New role; omitted: unchanged")
    disabled: bool | None = Field(
        default=None, description="true: the user can no longer log in; omitted: unchanged"
    )


class UserInfo(BaseModel):
    model_config = ConfigDict(from_attributes=True)
    id: int
    username: str
    role: Role
    is_active: bool
    created_at: datetime


class AuditEntryInfo(BaseModel):
    model_config = ConfigDict(from_attributes=True)
    id: int
    at: datetime
    actor: str
    action: str
    target: str | None
    detail: dict[str, object]
