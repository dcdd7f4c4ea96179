"""Authentication dependencies: ``CurrentPrincipal`` and ``RequireRole(...)``."""

from __future__ import annotations

import hmac
import logging
import time
from concurrent.futures import ThreadPoolExecutor
from typing import Annotated

from fastapi import Depends, Request
from starlette.concurrency import run_in_threadpool

from ozmimic.auth import security, service
from ozmimic.auth.bearer_cache import BEARER_CACHE, refresh_in_background
from ozmimic.auth.principal import Principal
from ozmimic.auth.roles import Role
from ozmimic.auth.runtime import AuthRuntime
from ozmimic.errors import Forbidden, NotAuthenticated
from ozmimic.settings import Settings

SESSION_COOKIE = "ozmimic_session"
CSRF_COOKIE = "ozmimic_csrf"
CSRF_HEADER = "X-CSRF-Token"
SAFE_METHODS = frozenset({"GET", "HEAD", "OPTIONS"})
log = logging.getLogger("ozmimic.auth")


def _settings(request: Request) -> Settings:
    settings: Settings = request.app.state.settings
    return settings


async def get_principal(request: Request) -> Principal:
    """Authenticate in a short read transaction of its own (in the threadpool).

    Not the request's session: a long-poll must not hold a transaction (on SQLite, the
    write lock) while it waits. A bearer token seen moments ago needs no lookup at all.
    """
    runtime: AuthRuntime = request.app.state.runtime
    authorization = request.headers.get("authorization")
    if authorization:
        scheme, _, token = authorization.partition(" ")
        if scheme.lower() != "bearer" or not token.strip():
            raise NotAuthenticated("Authorization header must be 'Bearer <token>'")
        principal = await _bearer_principal(runtime, token.strip())
    else:
        cookie_value = request.cookies.get(SESSION_COOKIE)
        if not cookie_value:
            raise NotAuthenticated("log in or send 'Authorization: Bearer <token>'")
        principal, digest = await run_in_threadpool(_cookie_principal, runtime, cookie_value)
        if request.method not in SAFE_METHODS:
            _check_csrf(request, digest)
    request.state.principal = principal
    return principal


async def _bearer_principal(runtime: AuthRuntime, token: str) -> Principal:
    ttl = runtime.settings.auth_cache_seconds
    digest = security.token_digest(token)
    trusted = ttl > 0 and runtime.revocations.cache_usable()
    cached = BEARER_CACHE.get(digest, ttl) if trusted else None
    if cached is not None:
        if cached.age() > ttl / 2:
            refresh_in_background(
                BEARER_CACHE, digest, lambda: _refreshed(runtime, token), _REFRESHER.submit
            )
        return cached.principal
    generation, started = BEARER_CACHE.generation, time.monotonic()
    principal, stale = await run_in_threadpool(_lookup_bearer, runtime, token)
    # A person's token must stop at the very next request once they are disabled, deleted
    # or demoted. Where another process's revocation reaches this one only a moment after
    # its commit (PostgreSQL's NOTIFY), it is looked up every time, like a browser session.
    if ttl > 0 and (principal.user_id is None or runtime.revocations.immediate):
        BEARER_CACHE.put(digest, principal, generation, started)
    if stale:
        _touch_later(runtime, principal.id)
    return principal


def _lookup_bearer(runtime: AuthRuntime, token: str) -> tuple[Principal, bool]:
    with runtime.read_sessionmaker() as session:
        return service.principal_from_bearer(session, token)


def _refreshed(runtime: AuthRuntime, token: str) -> Principal:
    principal, stale = _lookup_bearer(runtime, token)
    if stale:
        _touch_later(runtime, principal.id)
    return principal


def _cookie_principal(runtime: AuthRuntime, cookie_value: str) -> tuple[Principal, str]:
    with runtime.read_sessionmaker() as session:
        return service.principal_from_cookie(session, cookie_value)


# Lookups of tokens in steady use, made ahead of their cache entry's expiry.
_REFRESHER = ThreadPoolExecutor(max_workers=1, thread_name_prefix="ozmimic-auth-refresh")

# "Last used" is bookkeeping: written by one background thread, at most once a minute per
# token and process, so no request ever waits for the SQLite write lock because of it.
_TOUCHER = ThreadPoolExecutor(max_workers=1, thread_name_prefix="ozmimic-token-touch")
_TOUCHED: dict[int, float] = {}
_TOUCH_EVERY_SECONDS = 60.0


def _touch_later(runtime: AuthRuntime, token_id: int) -> None:
    now = time.monotonic()
    if now - _TOUCHED.get(token_id, -_TOUCH_EVERY_SECONDS) < _TOUCH_EVERY_SECONDS:
        return
    _TOUCHED[token_id] = now

    def touch() -> None:
        try:
            with runtime.sessionmaker.begin() as session:
                service.touch_token(session, token_id)
        except Exception:
            log.warning("could not record the last use of token %s", token_id, exc_info=True)

    _TOUCHER.submit(touch)


def _check_csrf(request: Request, session_digest: str) -> None:
    sent = request.headers.get(CSRF_HEADER, "")
    cookie = request.cookies.get(CSRF_COOKIE, "")
    expected = security.csrf_token_for(_settings(request).secret_key, session_digest)
    if not sent or not hmac.compare_digest(sent, cookie) or not hmac.compare_digest(sent, expected):
        raise Forbidden(
            f"missing or wrong {CSRF_HEADER} header (copy it from the {CSRF_COOKIE} cookie)",
            field=CSRF_HEADER,
        )


CurrentPrincipal = Annotated[Principal, Depends(get_principal)]


class RequireRole:
    """Dependency admitting the named roles (admin is always admitted)."""

    def __init__(self, *roles: Role) -> None:
        self.roles = frozenset(roles) | {"admin"}

    async def __call__(self, principal: CurrentPrincipal) -> Principal:
        if principal.role not in self.roles:
            allowed = ", ".join(sorted(self.roles))
            raise Forbidden(f"role {principal.role!r} may not do this (allowed: {allowed})")
        return principal


AnyRole = Annotated[Principal, Depends(RequireRole("robot", "wizard", "researcher"))]
People = Annotated[Principal, Depends(RequireRole("wizard", "researcher"))]
Robots = Annotated[Principal, Depends(RequireRole("robot"))]
Wizards = Annotated[Principal, Depends(RequireRole("wizard"))]
Researchers = Annotated[Principal, Depends(RequireRole("researcher"))]
Admins = Annotated[Principal, Depends(RequireRole())]
