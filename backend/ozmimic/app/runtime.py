"""Process-wide state of a running service, built in the app's lifespan."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Annotated

from fastapi import Depends, Request
from sqlalchemy import Engine, orm
from sqlalchemy.orm import Session

from ozmimic.auth.limiter import LoginRateLimiter
from ozmimic.auth.revocation import RevocationWatch
from ozmimic.dialogs.deadlines import DeadlineAlarm
from ozmimic.domain import Domain
from ozmimic.events.bus import EventBus
from ozmimic.events.waiters import DialogWaiters
from ozmimic.registry.cache import ActiveModelCache
from ozmimic.settings import Settings


@dataclass
class Runtime:
    """Everything a request may need besides its own database session."""

    settings: Settings
    domain: Domain
    engine: Engine
    sessionmaker: orm.sessionmaker[Session]
    read_sessionmaker: orm.sessionmaker[Session]
    models: ActiveModelCache
    bus: EventBus
    waiters: DialogWaiters
    login_limiter: LoginRateLimiter
    # Asked before a bearer token is answered from the cache (auth.revocation).
    revocations: RevocationWatch = field(default_factory=RevocationWatch)
    # Rung when a supervised proposal's deadline is stored (dialogs.deadlines).
    deadline_alarm: DeadlineAlarm = field(default_factory=DeadlineAlarm)


async def get_runtime(request: Request) -> Runtime:
    runtime: Runtime = request.app.state.runtime
    return runtime


RuntimeDep = Annotated[Runtime, Depends(get_runtime)]
