"""Users, logins, tokens: the rules. Services only flush; the request commits."""

from __future__ import annotations

import secrets
from dataclasses import dataclass
from datetime import UTC, datetime, timedelta

from sqlalchemy.orm import Session

from ozmimic.auth import security
from ozmimic.auth.bearer_cache import BEARER_CACHE
from ozmimic.auth.principal import Principal
from ozmimic.auth.repository import (
    AuditRepository,
    TokenRepository,
    UserRepository,
    WebSessionRepository,
)
from ozmimic.auth.roles import PERSON_ROLES, ROLES
from ozmimic.db.base import utcnow
from ozmimic.db.session import on_commit
from ozmimic.errors import Conflict, InvalidInput, NotAuthenticated, NotFound
from ozmimic.models import ApiToken, User, WebSession

TOKEN_TOUCH_INTERVAL = timedelta(minutes=1)


def _aware(moment: datetime) -> datetime:
    # SQLite hands back naive datetimes even for timezone=True columns; they were stored as UTC.
    return moment if moment.tzinfo else moment.replace(tzinfo=UTC)


def create_user(session: Session, username: str, password: str, role: str, actor: str) -> User:
    if role not in PERSON_ROLES:
        raise InvalidInput(f"role must be one of {', '.join(PERSON_ROLES)}", field="role")
    if len(password) < 8:
        raise InvalidInput("password must have at least 8 characters", field="password")
    users = UserRepository(session)
    if users.by_username(username) is not None:
        raise Conflict(f"user {username!r} already exists", field="username")
    user = users.add(
        User(username=username, password_hash=security.hash_password(password), role=role)
    )
    AuditRepository(session).record(actor, "user.create", f"user:{username}", role=role)
    return user


def set_password(session: Session, username: str, password: str, actor: str) -> User:
    user = UserRepository(session).by_username(username)
    if user is None:
        raise NotFound(f"no user {username!r}", field="username")
    user.password_hash = security.hash_password(password)
    AuditRepository(session).record(actor, "user.password", f"user:{username}")
    session.flush()
    return user


def find_user(session: Session, user_id: int | None = None, username: str | None = None) -> User:
    """The user by id or by name; NotFound naming the field that was given."""
    users = UserRepository(session)
    if user_id is not None:
        user = users.by_id(user_id)
        if user is None:
            raise NotFound(f"no user with id {user_id}", field="user_id")
        return user
    user = users.by_username(username or "")
    if user is None:
        raise NotFound(f"no user {username!r}", field="username")
    return user


def update_user(
    session: Session, user: User, actor: str, role: str | None = None, disabled: bool | None = None
) -> User:
    """Change a user's role and/or disable them; each real change gets an audit entry."""
    if role is not None and role not in PERSON_ROLES:
        raise InvalidInput(f"role must be one of {', '.join(PERSON_ROLES)}", field="role")
    new_role = role if role is not None else user.role
    new_active = (not disabled) if disabled is not None else user.is_active
    # Without an active admin nobody could create users or tokens again but the CLI.
    was_admin = user.role == "admin" and user.is_active
    stays_admin = new_role == "admin" and new_active
    if was_admin and not stays_admin and UserRepository(session).active_admins() <= 1:
        raise Conflict(
            "the last active admin cannot be demoted or disabled",
            field="role" if new_role != "admin" else "disabled",
        )
    audit = AuditRepository(session)
    target = f"user:{user.username}"
    if new_role != user.role:
        audit.record(actor, "user.role_changed", target, old=user.role, new=new_role)
        user.role = new_role
    if new_active != user.is_active:
        action = "user.enabled" if new_active else "user.disabled"
        audit.record(actor, action, target, old=user.is_active, new=new_active)
        user.is_active = new_active
    session.flush()
    return user


def authenticate(session: Session, username: str, password: str) -> User | None:
    user = UserRepository(session).by_username(username)
    ok = security.verify_password(user.password_hash if user else None, password)
    if not ok or user is None or not user.is_active:
        return None
    return user


@dataclass(frozen=True)
class StartedSession:
    cookie_value: str
    csrf_token: str
    expires_at: datetime


def start_session(
    session: Session, user: User, secret_key: str, lifetime: timedelta
) -> StartedSession:
    cookie_value = secrets.token_urlsafe(32)
    digest = security.token_digest(cookie_value)
    expires_at = utcnow() + lifetime
    WebSessionRepository(session).add(
        WebSession(token_hash=digest, user_id=user.id, expires_at=expires_at)
    )
    return StartedSession(cookie_value, security.csrf_token_for(secret_key, digest), expires_at)


def end_session(session: Session, cookie_value: str) -> None:
    WebSessionRepository(session).revoke(security.token_digest(cookie_value), utcnow())


def principal_from_cookie(session: Session, cookie_value: str) -> tuple[Principal, str]:
    """The person behind a session cookie, and the cookie's digest (for the CSRF check)."""
    digest = security.token_digest(cookie_value)
    web_session = WebSessionRepository(session).by_digest(digest)
    if (
        web_session is None
        or web_session.revoked_at is not None
        or _aware(web_session.expires_at) <= utcnow()
    ):
        raise NotAuthenticated("session expired or logged out; log in again")
    user = UserRepository(session).by_id(web_session.user_id)
    if user is None or not user.is_active:
        raise NotAuthenticated("session expired or logged out; log in again")
    principal = Principal("user", user.id, user.username, user.role, via="cookie")  # type: ignore[arg-type]
    return principal, digest


def principal_from_bearer(session: Session, token: str) -> tuple[Principal, bool]:
    """The token's principal, and whether its last-use time is due for an update."""
    record = TokenRepository(session).by_digest(security.token_digest(token))
    if record is None:
        raise NotAuthenticated("unknown bearer token")
    if record.revoked_at is not None:
        raise NotAuthenticated("bearer token was revoked")
    stale = record.last_used_at is None or (
        utcnow() - _aware(record.last_used_at) > TOKEN_TOUCH_INTERVAL
    )
    principal = Principal("token", record.id, record.name, record.role, robot=record.robot)  # type: ignore[arg-type]
    return principal, stale


def touch_token(session: Session, token_id: int) -> None:
    TokenRepository(session).touch(token_id, utcnow())


def create_token(
    session: Session, name: str, role: str, robot: str | None, actor: str
) -> tuple[ApiToken, str]:
    if role not in ROLES:
        raise InvalidInput(f"role must be one of {', '.join(ROLES)}", field="role")
    if role == "robot" and not robot:
        raise InvalidInput("a robot token needs the robot name it acts for", field="robot")
    if role != "robot" and robot:
        raise InvalidInput("only robot tokens are bound to a robot", field="robot")
    token = security.new_token()
    record = TokenRepository(session).add(
        ApiToken(
            name=name,
            role=role,
            robot=robot,
            token_hash=security.token_digest(token),
            prefix=token[: len(security.TOKEN_PREFIX) + 4],
        )
    )
    AuditRepository(session).record(actor, "token.create", f"token:{record.id}", role=role)
    return record, token


def list_tokens(session: Session) -> list[ApiToken]:
    return TokenRepository(session).list()


def revoke_token(session: Session, token_id: int, actor: str) -> ApiToken:
    record = TokenRepository(session).by_id(token_id)
    if record is None:
        raise NotFound(f"no token with id {token_id}", field="token_id")
    if record.revoked_at is None:
        record.revoked_at = utcnow()
        AuditRepository(session).record(actor, "token.revoke", f"token:{token_id}")
        session.flush()
        on_commit(session, BEARER_CACHE.clear)
    return record


def admin_exists(session: Session) -> bool:
    return UserRepository(session).exists_with_role("admin")
