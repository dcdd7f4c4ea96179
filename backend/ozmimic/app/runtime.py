"""Process-wide state of a running service, built in the app's lifespan.

The areas never import this module: each one states the part it reads as a Protocol in
its own ``runtime.py`` (``AuthRuntime``, ``DialogsRuntime``, …) and takes the runtime
through its own ``RuntimeDep``. `_gives_every_area_what_it_needs` lets mypy check that
this class provides each of them.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Annotated

from fastapi import Depends
from sqlalchemy import Engine, orm
from sqlalchemy.orm import Session

from ozmimic.auth.limiter import LoginRateLimiter
from ozmimic.auth.revocation import RevocationWatch
from ozmimic.auth.runtime import AuthRuntime
from ozmimic.bus.events import EventBus
from ozmimic.bus.waiters import DialogWaiters
from ozmimic.db.session import process_runtime
from ozmimic.demo.runtime import DemoRuntime
from ozmimic.dialogs.alarm import DeadlineAlarm
from ozmimic.dialogs.runtime import DialogsRuntime
from ozmimic.domain import Domain
from ozmimic.domain_api.runtime import DomainApiRuntime
from ozmimic.events.runtime import EventsRuntime
from ozmimic.ops.runtime import OpsRuntime
from ozmimic.registry.cache import ActiveModelCache
from ozmimic.registry.runtime import RegistryRuntime
from ozmimic.retraining.runtime import RetrainingRuntime
from ozmimic.review.runtime import ReviewRuntime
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


RuntimeDep = Annotated[Runtime, Depends(process_runtime)]


AreaRuntimes = tuple[
    AuthRuntime,
    DemoRuntime,
    DialogsRuntime,
    DomainApiRuntime,
    EventsRuntime,
    OpsRuntime,
    RegistryRuntime,
    RetrainingRuntime,
    ReviewRuntime,
]


def _gives_every_area_what_it_needs(runtime: Runtime) -> AreaRuntimes:
    """Never called: mypy fails here when Runtime lacks what an area's Protocol asks for."""
    return (runtime, runtime, runtime, runtime, runtime, runtime, runtime, runtime, runtime)
