"""Users, logins, tokens: the rules. Services only flush; the request commits."""

from __future__ import annotations

import secrets
from dataclasses import dataclass
from datetime import datetime, timedelta

from sqlalchemy.orm import Session

from ozmimic.auth import security
from ozmimic.auth.principal import Principal
from ozmimic.auth.repository import (
    AuditRepository,
    TokenRepository,
    UserRepository,
    WebSessionRepository,
)
from ozmimic.auth.revocation import announce_revocation
from ozmimic.auth.roles import PERSON_ROLES, ROLES, covers
from ozmimic.db.base import aware, utcnow
from ozmimic.errors import Conflict, InvalidInput, NotAuthenticated, NotFound
from ozmimic.orm import ApiToken, User, WebSession

TOKEN_TOUCH_INTERVAL = timedelta(minutes=1)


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
    """Change a user's role and/or disable them; each real change gets an audit entry.

    Disabling a user, or giving them a role that does not cover the old one (anything but a
    promotion to admin), revokes their logins and tokens at once: they log in again, and
    an admin makes them new tokens, under the new role.
    """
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
    loses_rights = new_role != user.role and not covers(new_role, user.role)
    disabling = user.is_active and not new_active
    if new_role != user.role:
        audit.record(actor, "user.role_changed", target, old=user.role, new=new_role)
        user.role = new_role
    if new_active != user.is_active:
        action = "user.enabled" if new_active else "user.disabled"
        audit.record(actor, action, target, old=user.is_active, new=new_active)
        user.is_active = new_active
    session.flush()
    if disabling or loses_rights:
        revoke_credentials(session, user, actor, why="disabled" if disabling else "role_changed")
    return user


def disable_user(session: Session, user: User, actor: str) -> RevokedCredentials:
    """``update_user(disabled=True)``, telling what it revoked."""
    before = set(TokenRepository(session).ids_of_user(user.id, live_only=True))
    sessions = WebSessionRepository(session).live_of_user(user.id)
    update_user(session, user, actor, disabled=True)
    return RevokedCredentials(sorted(before), sessions)


def list_users_with_tokens(session: Session) -> list[tuple[User, int]]:
    """Every user with how many live tokens they own."""
    live = TokenRepository(session).live_counts_by_user()
    return [(user, live.get(user.id, 0)) for user in UserRepository(session).list()]


@dataclass(frozen=True)
class RevokedCredentials:
    token_ids: list[int]
    sessions: int


def revoke_credentials(session: Session, user: User, actor: str, why: str) -> RevokedCredentials:
    """End every login and revoke every live token of ``user``, in every process at once."""
    now = utcnow()
    tokens = TokenRepository(session)
    token_ids = tokens.ids_of_user(user.id, live_only=True)
    tokens.revoke_many(token_ids, now)
    sessions = WebSessionRepository(session).revoke_of_user(user.id, now)
    if token_ids or sessions:
        AuditRepository(session).record(
            actor,
            "user.credentials_revoked",
            f"user:{user.username}",
            why=why,
            tokens=token_ids,
            sessions=sessions,
        )
    # Also with nothing to revoke here: a cache may still hold a token of theirs as valid.
    announce_revocation(session)
    return RevokedCredentials(token_ids, sessions)


def delete_user(session: Session, user: User, actor: str) -> RevokedCredentials:
    """Delete a user with their logins and tokens; the audit entry names what went."""
    users = UserRepository(session)
    if user.role == "admin" and user.is_active and users.active_admins() <= 1:
        raise Conflict("the last active admin cannot be deleted")
    tokens = TokenRepository(session)
    token_ids = tokens.ids_of_user(user.id)
    tokens.delete_of_user(user.id)
    sessions = WebSessionRepository(session).delete_of_user(user.id)
    AuditRepository(session).record(
        actor,
        "user.deleted",
        f"user:{user.username}",
        role=user.role,
        was_active=user.is_active,
        tokens=token_ids,
        sessions=sessions,
    )
    users.delete(user)
    announce_revocation(session)
    return RevokedCredentials(token_ids, sessions)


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
        or aware(web_session.expires_at) <= utcnow()
    ):
        raise NotAuthenticated("session expired or logged out; log in again")
    user = UserRepository(session).by_id(web_session.user_id)
    if user is None or not user.is_active:
        raise NotAuthenticated("session expired or logged out; log in again")
    principal = Principal(
        "user",
        user.id,
        user.username,
        user.role,  # type: ignore[arg-type]
        via="cookie",
        user_id=user.id,
    )
    return principal, digest


def principal_from_bearer(session: Session, token: str) -> tuple[Principal, bool]:
    """The token's principal, and whether its last-use time is due for an update.

    A person's token acts for that person: it is refused once they are disabled, deleted
    or no longer hold its role, whether or not the token itself was marked revoked.
    """
    row = TokenRepository(session).lookup(security.token_digest(token))
    if row is None:
        raise NotAuthenticated("unknown bearer token")
    if row.revoked_at is not None:
        raise NotAuthenticated("bearer token was revoked")
    if row.role != "robot":
        if row.owner_active is None:
            raise NotAuthenticated("bearer token has no owner")
        if not row.owner_active:
            raise NotAuthenticated("the bearer token's owner is disabled")
        if not covers(row.owner_role, row.role):
            raise NotAuthenticated(f"the bearer token's owner no longer has role {row.role}")
    stale = row.last_used_at is None or (utcnow() - aware(row.last_used_at) > TOKEN_TOUCH_INTERVAL)
    principal = Principal(
        "token",
        row.id,
        row.name,
        row.role,
        robot=row.robot,
        user_id=row.user_id,
    )
    return principal, stale


def touch_token(session: Session, token_id: int) -> None:
    TokenRepository(session).touch(token_id, utcnow())


def create_token(
    session: Session,
    name: str,
    role: str,
    robot: str | None,
    actor: str,
    owner: User | None = None,
) -> tuple[ApiToken, str]:
    """A new token; a robot token belongs to ``robot``, any other one to ``owner``, a person
    whose role covers the token's (see ``roles.covers``)."""
    if role not in ROLES:
        raise InvalidInput(f"role must be one of {', '.join(ROLES)}", field="role")
    if role == "robot":
        if not robot:
            raise InvalidInput("a robot token needs the robot name it acts for", field="robot")
        if owner is not None:
            raise InvalidInput("a robot token belongs to its robot, not to a person", field="user")
    else:
        if robot:
            raise InvalidInput("only robot tokens are bound to a robot", field="robot")
        if owner is None:
            raise InvalidInput(
                f"a {role} token belongs to a person: name the user it acts for", field="user"
            )
        if not owner.is_active:
            raise InvalidInput(f"user {owner.username!r} is disabled", field="user")
        if not covers(owner.role, role):
            raise InvalidInput(
                f"user {owner.username!r} is a {owner.role} and cannot hold a {role} token",
                field="role",
            )
    token = security.new_token()
    record = TokenRepository(session).add(
        ApiToken(
            name=name,
            role=role,
            robot=robot,
            token_hash=security.token_digest(token),
            prefix=token[: len(security.TOKEN_PREFIX) + 4],
            user_id=owner.id if owner is not None else None,
            created_by=actor,
        )
    )
    owned_by = f"user:{owner.username}" if owner is not None else f"robot:{robot}"
    AuditRepository(session).record(
        actor, "token.create", f"token:{record.id}", role=role, owner=owned_by
    )
    return record, token


def token_owner(
    session: Session, principal: Principal, role: str, username: str | None
) -> User | None:
    """Whom a token made by ``principal`` belongs to: the named user, else (for a person's
    role) the person behind the caller; robot tokens belong to no person."""
    users = UserRepository(session)
    if username is not None:
        user = users.by_username(username)
        if user is None:
            raise NotFound(f"no user {username!r}", field="user")
        return user
    if role == "robot":
        return None
    user = users.by_id(principal.user_id) if principal.user_id is not None else None
    if user is None:
        raise InvalidInput("name the user this token belongs to", field="user")
    return user


def list_tokens(session: Session) -> list[tuple[ApiToken, str | None]]:
    """Every token with its owner's username (None: a robot token)."""
    return TokenRepository(session).list_with_owners()


def owner_name(session: Session, token: ApiToken) -> str | None:
    return TokenRepository(session).owner_name(token)


def owner_of(token: ApiToken, username: str | None) -> str:
    """``user:<name>`` or ``robot:<name>``: whom a token belongs to."""
    return f"user:{username}" if token.user_id is not None else f"robot:{token.robot}"


def revoke_token(session: Session, token_id: int, actor: str) -> ApiToken:
    record = TokenRepository(session).by_id(token_id)
    if record is None:
        raise NotFound(f"no token with id {token_id}", field="token_id")
    if record.revoked_at is None:
        record.revoked_at = utcnow()
        AuditRepository(session).record(actor, "token.revoke", f"token:{token_id}")
        session.flush()
        announce_revocation(session)
    return record


def admin_exists(session: Session) -> bool:
    return UserRepository(session).exists_with_role("admin")
