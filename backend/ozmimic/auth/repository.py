"""Every query of the auth area."""

from __future__ import annotations

from datetime import datetime
from typing import Any

from sqlalchemy import bindparam, delete, func, select, update
from sqlalchemy.orm import Session

from ozmimic.orm import ApiToken, AuditEntry, User, WebSession

# Built once: every robot's token is looked up again every few seconds (the bearer cache's
# refresh), and building the statement costs about what running it does. Columns, not an
# ORM instance: with the owner's state in the same row, one statement answers it all.
_TOKEN_BY_DIGEST = (
    select(
        ApiToken.id,
        ApiToken.name,
        ApiToken.role,
        ApiToken.robot,
        ApiToken.user_id,
        ApiToken.last_used_at,
        ApiToken.revoked_at,
        User.username.label("owner_name"),
        User.role.label("owner_role"),
        User.is_active.label("owner_active"),
    )
    .outerjoin(User, User.id == ApiToken.user_id)
    .where(ApiToken.token_hash == bindparam("digest"))
)
_WEB_SESSION_BY_DIGEST = select(WebSession).where(WebSession.token_hash == bindparam("digest"))


class UserRepository:
    def __init__(self, session: Session) -> None:
        self.session = session

    def by_username(self, username: str) -> User | None:
        return self.session.scalar(select(User).where(User.username == username))

    def by_id(self, user_id: int) -> User | None:
        return self.session.get(User, user_id)

    def list(self) -> list[User]:
        return list(self.session.scalars(select(User).order_by(User.id)))

    def active_admins(self) -> int:
        query = select(func.count(User.id)).where(User.role == "admin", User.is_active.is_(True))
        return int(self.session.scalar(query) or 0)

    def exists_with_role(self, role: str) -> bool:
        return self.session.scalar(select(User.id).where(User.role == role).limit(1)) is not None

    def add(self, user: User) -> User:
        self.session.add(user)
        self.session.flush()
        return user

    def delete(self, user: User) -> None:
        self.session.delete(user)
        self.session.flush()


class TokenRepository:
    def __init__(self, session: Session) -> None:
        self.session = session

    def lookup(self, digest: str) -> Any:
        """The token with its owner's name, role and state (``owner_*``; None for robots)."""
        return self.session.execute(_TOKEN_BY_DIGEST, {"digest": digest}).first()

    def by_id(self, token_id: int) -> ApiToken | None:
        return self.session.get(ApiToken, token_id)

    def list_with_owners(self) -> list[tuple[ApiToken, str | None]]:
        """Every token with its owner's username (None for robot tokens)."""
        query = (
            select(ApiToken, User.username)
            .outerjoin(User, User.id == ApiToken.user_id)
            .order_by(ApiToken.id)
        )
        return [(token, owner) for token, owner in self.session.execute(query)]

    def owner_name(self, token: ApiToken) -> str | None:
        if token.user_id is None:
            return None
        return self.session.scalar(select(User.username).where(User.id == token.user_id))

    def ids_of_user(self, user_id: int, live_only: bool = False) -> list[int]:
        query = select(ApiToken.id).where(ApiToken.user_id == user_id).order_by(ApiToken.id)
        if live_only:
            query = query.where(ApiToken.revoked_at.is_(None))
        return list(self.session.scalars(query))

    def live_counts_by_user(self) -> dict[int, int]:
        query = (
            select(ApiToken.user_id, func.count(ApiToken.id))
            .where(ApiToken.user_id.is_not(None), ApiToken.revoked_at.is_(None))
            .group_by(ApiToken.user_id)
        )
        return {
            user_id: int(n) for user_id, n in self.session.execute(query) if user_id is not None
        }

    def revoke_many(self, token_ids: list[int], when: datetime) -> None:
        if token_ids:
            self.session.execute(
                update(ApiToken).where(ApiToken.id.in_(token_ids)).values(revoked_at=when)
            )

    def delete_of_user(self, user_id: int) -> None:
        self.session.execute(delete(ApiToken).where(ApiToken.user_id == user_id))

    def add(self, token: ApiToken) -> ApiToken:
        self.session.add(token)
        self.session.flush()
        return token

    def touch(self, token_id: int, when: datetime) -> None:
        self.session.execute(
            update(ApiToken).where(ApiToken.id == token_id).values(last_used_at=when)
        )


class WebSessionRepository:
    def __init__(self, session: Session) -> None:
        self.session = session

    def by_digest(self, digest: str) -> WebSession | None:
        return self.session.scalar(_WEB_SESSION_BY_DIGEST, {"digest": digest})

    def add(self, web_session: WebSession) -> WebSession:
        self.session.add(web_session)
        self.session.flush()
        return web_session

    def revoke(self, digest: str, when: datetime) -> None:
        self.session.execute(
            update(WebSession).where(WebSession.token_hash == digest).values(revoked_at=when)
        )

    def live_of_user(self, user_id: int) -> int:
        live = (WebSession.user_id == user_id, WebSession.revoked_at.is_(None))
        return int(self.session.scalar(select(func.count(WebSession.id)).where(*live)) or 0)

    def revoke_of_user(self, user_id: int, when: datetime) -> int:
        """End every live login of a user; how many there were."""
        live = (WebSession.user_id == user_id, WebSession.revoked_at.is_(None))
        count = self.live_of_user(user_id)
        if count:
            self.session.execute(update(WebSession).where(*live).values(revoked_at=when))
        return count

    def delete_of_user(self, user_id: int) -> int:
        """Forget every login of a user (live or not); how many live ones there were."""
        count = self.live_of_user(user_id)
        self.session.execute(delete(WebSession).where(WebSession.user_id == user_id))
        return count


class AuditRepository:
    def __init__(self, session: Session) -> None:
        self.session = session

    def record(self, actor: str, action: str, target: str | None = None, **detail: Any) -> None:
        self.session.add(AuditEntry(actor=actor, action=action, target=target, detail=detail))

    def recent(self, limit: int = 200) -> list[AuditEntry]:
        query = select(AuditEntry).order_by(AuditEntry.id.desc()).limit(limit)
        return list(self.session.scalars(query))
