"""Every query of the auth area."""

from __future__ import annotations

from datetime import datetime
from typing import Any

from sqlalchemy import bindparam, func, select, update
from sqlalchemy.orm import Session

from ozmimic.models import ApiToken, AuditEntry, User, WebSession

# Built once: every robot's token is looked up again every few seconds (the bearer cache's
# refresh), and building the statement costs about what running it does.
_TOKEN_BY_DIGEST = select(ApiToken).where(ApiToken.token_hash == bindparam("digest"))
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


class TokenRepository:
    def __init__(self, session: Session) -> None:
        self.session = session

    def by_digest(self, digest: str) -> ApiToken | None:
        return self.session.scalar(_TOKEN_BY_DIGEST, {"digest": digest})

    def by_id(self, token_id: int) -> ApiToken | None:
        return self.session.get(ApiToken, token_id)

    def list(self) -> list[ApiToken]:
        return list(self.session.scalars(select(ApiToken).order_by(ApiToken.id)))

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


class AuditRepository:
    def __init__(self, session: Session) -> None:
        self.session = session

    def record(self, actor: str, action: str, target: str | None = None, **detail: Any) -> None:
        self.session.add(AuditEntry(actor=actor, action=action, target=target, detail=detail))

    def recent(self, limit: int = 200) -> list[AuditEntry]:
        query = select(AuditEntry).order_by(AuditEntry.id.desc()).limit(limit)
        return list(self.session.scalars(query))
