"""/api/v1/auth, /api/v1/tokens, /api/v1/users, /api/v1/audit."""

from __future__ import annotations

from datetime import timedelta
from typing import Annotated, Any

from fastapi import APIRouter, Path, Request, Response, status
from fastapi.responses import JSONResponse

from ozmimic.auth import service
from ozmimic.auth.deps import CSRF_COOKIE, SESSION_COOKIE, Admins, AnyRole, CurrentPrincipal
from ozmimic.auth.limiter import LoginRateLimiter
from ozmimic.auth.repository import AuditRepository, UserRepository
from ozmimic.auth.schemas import (
    AuditEntryInfo,
    LoginRequest,
    LoginResponse,
    MeResponse,
    TokenCreate,
    TokenCreated,
    TokenInfo,
    UserCreate,
    UserInfo,
    UserUpdate,
)
from ozmimic.db.session import SessionDep, UnitOfWorkRoute
from ozmimic.errors import NotAuthenticated, TooManyRequests
from ozmimic.settings import Settings

router = APIRouter(prefix="/api/v1", tags=["auth"], route_class=UnitOfWorkRoute)
UserId = Annotated[int, Path(ge=1, le=2**31 - 1)]


def _me(principal: CurrentPrincipal) -> MeResponse:
    return MeResponse(
        kind=principal.kind, name=principal.name, role=principal.role, robot=principal.robot
    )


@router.post("/auth/login", operation_id="login", response_model=LoginResponse)
def login(body: LoginRequest, request: Request, response: Response, session: SessionDep) -> Any:
    """Log in with a password (no credentials needed). Sets the session and CSRF cookies."""
    settings: Settings = request.app.state.settings
    limiter: LoginRateLimiter = request.app.state.login_limiter
    client = request.client.host if request.client else "unknown"
    keys = (f"user:{body.username}", f"ip:{client}")
    wait = limiter.retry_after(*keys)
    if wait > 0:
        raise TooManyRequests(
            f"too many failed logins; try again in {int(wait) + 1} s", retry_after=int(wait) + 1
        )
    user = service.authenticate(session, body.username, body.password)
    audit = AuditRepository(session)
    if user is None:
        limiter.record_failure(*keys)
        audit.record(body.username, "login.failed", client=client)
        # Returned, not raised: the audit entry of the failure must be committed.
        error = NotAuthenticated("wrong username or password")
        return JSONResponse(status_code=error.status_code, content=error.to_body())
    limiter.reset(f"user:{body.username}")
    started = service.start_session(
        session, user, settings.secret_key, timedelta(hours=settings.session_hours)
    )
    audit.record(user.username, "login", client=client)
    max_age = int(settings.session_hours * 3600)
    response.set_cookie(
        SESSION_COOKIE,
        started.cookie_value,
        max_age=max_age,
        httponly=True,
        samesite="strict",
        secure=settings.cookie_secure,
        path="/",
    )
    response.set_cookie(
        CSRF_COOKIE,
        started.csrf_token,
        max_age=max_age,
        httponly=False,
        samesite="strict",
        secure=settings.cookie_secure,
        path="/",
    )
    return LoginResponse(
        user=MeResponse(kind="user", name=user.username, role=user.role),
        csrf_token=started.csrf_token,
    )


@router.post("/auth/logout", operation_id="logout", status_code=status.HTTP_204_NO_CONTENT)
def logout(request: Request, principal: CurrentPrincipal, session: SessionDep) -> Response:
    """End the browser session (any logged-in role)."""
    cookie_value = request.cookies.get(SESSION_COOKIE)
    if cookie_value and principal.via == "cookie":
        service.end_session(session, cookie_value)
        AuditRepository(session).record(principal.name, "logout")
    response = Response(status_code=status.HTTP_204_NO_CONTENT)
    response.delete_cookie(SESSION_COOKIE, path="/")
    response.delete_cookie(CSRF_COOKIE, path="/")
    return response


@router.get("/auth/me", operation_id="getMe", response_model=MeResponse)
def me(principal: AnyRole) -> MeResponse:
    """Who am I (any role)."""
    return _me(principal)


@router.get("/tokens", operation_id="listTokens", response_model=list[TokenInfo])
def list_tokens(_: Admins, session: SessionDep) -> list[TokenInfo]:
    """Every bearer token with its owner, revoked ones included (admin)."""
    return [
        TokenInfo.of(token, service.owner_of(token, username))
        for token, username in service.list_tokens(session)
    ]


@router.post("/tokens", operation_id="createToken", response_model=TokenCreated, status_code=201)
def create_token(body: TokenCreate, principal: Admins, session: SessionDep) -> TokenCreated:
    """Create a bearer token; the token itself is in this response only (admin).

    A robot token belongs to its robot; any other to a person (`user`, default: the
    caller), whose role must cover the token's, and it dies with them."""
    owner = service.token_owner(session, principal, body.role, body.user)
    record, token = service.create_token(
        session, body.name, body.role, body.robot, actor=principal.label, owner=owner
    )
    info = TokenInfo.of(record, service.owner_of(record, owner.username if owner else None))
    return TokenCreated(**info.model_dump(), token=token)


@router.delete("/tokens/{token_id}", operation_id="revokeToken", response_model=TokenInfo)
def revoke_token(token_id: int, principal: Admins, session: SessionDep) -> TokenInfo:
    """Revoke a token at once, in every process (admin)."""
    record = service.revoke_token(session, token_id, principal.label)
    return TokenInfo.of(record, service.owner_of(record, service.owner_name(session, record)))


@router.get("/users", operation_id="listUsers", response_model=list[UserInfo])
def list_users(_: Admins, session: SessionDep) -> list[UserInfo]:
    """Every user (admin)."""
    return [UserInfo.model_validate(u) for u in UserRepository(session).list()]


@router.post("/users", operation_id="createUser", response_model=UserInfo, status_code=201)
def create_user(body: UserCreate, principal: Admins, session: SessionDep) -> UserInfo:
    """Create a wizard, researcher or admin account (admin)."""
    user = service.create_user(session, body.username, body.password, body.role, principal.label)
    return UserInfo.model_validate(user)


@router.patch("/users/{user_id}", operation_id="updateUser", response_model=UserInfo)
def update_user(user_id: int, body: UserUpdate, principal: Admins, session: SessionDep) -> UserInfo:
    """Change a user's role or disable their login; audited (admin). Disabling, or a role
    that does not cover the old one, revokes their sessions and tokens at once."""
    user = service.find_user(session, user_id=user_id)
    updated = service.update_user(
        session, user, principal.label, role=body.role, disabled=body.disabled
    )
    return UserInfo.model_validate(updated)


@router.delete(
    "/users/{user_id}", operation_id="deleteUser", status_code=status.HTTP_204_NO_CONTENT
)
def delete_user(user_id: UserId, principal: Admins, session: SessionDep) -> Response:
    """Delete a user with their sessions and tokens (refused at once everywhere); audited
    with what was removed (admin). The last active admin cannot be deleted (409)."""
    service.delete_user(session, service.find_user(session, user_id=user_id), principal.label)
    return Response(status_code=status.HTTP_204_NO_CONTENT)


@router.get("/audit", operation_id="listAuditLog", response_model=list[AuditEntryInfo])
def audit_log(_: Admins, session: SessionDep, limit: int = 200) -> list[AuditEntryInfo]:
    """The most recent audit entries, newest first (admin)."""
    limit = max(1, min(limit, 1000))
    return [AuditEntryInfo.model_validate(e) for e in AuditRepository(session).recent(limit)]
