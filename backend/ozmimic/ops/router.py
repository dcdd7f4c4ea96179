"""/ready (probe: no credentials from this machine) and /metrics (researcher or admin)."""

from __future__ import annotations

import logging
from typing import Annotated

from fastapi import APIRouter, Depends, Request, Response
from fastapi.responses import JSONResponse
from prometheus_client import CONTENT_TYPE_LATEST, REGISTRY, generate_latest
from sqlalchemy import text
from sqlalchemy.exc import SQLAlchemyError

from ozmimic.auth.deps import RequireRole, get_principal
from ozmimic.auth.principal import Principal
from ozmimic.errors import ServiceError
from ozmimic.ops import metrics
from ozmimic.ops.network import is_loopback
from ozmimic.ops.runtime import RuntimeDep
from ozmimic.ops.schemas import Readiness
from ozmimic.registry.repository import ModelVersionRepository

router = APIRouter(tags=["operations"])
log = logging.getLogger("ozmimic.ops")
MetricsReader = Annotated[Principal, Depends(RequireRole("researcher"))]


async def loopback_or_authenticated(request: Request) -> None:
    """Health checks on the machine itself (compose, systemd) need no token; others do.

    A proxy on another host is not loopback, so the world never reaches /ready unnamed.
    """
    if not is_loopback(request.client.host if request.client else None):
        await get_principal(request)


@router.get(
    "/ready",
    operation_id="getReadiness",
    response_model=Readiness,
    responses={503: {"model": Readiness, "description": "Not ready (database or model)"}},
)
def ready(
    runtime: RuntimeDep, _: Annotated[None, Depends(loopback_or_authenticated)]
) -> JSONResponse:
    """Readiness probe: the database answers and the active model loads (any role; no
    credentials needed from loopback)."""
    database = model = False
    message = None
    try:
        with runtime.read_sessionmaker() as session:
            session.execute(text("SELECT 1"))
            database = True
            runtime.models.get(session)
            model = True
    except SQLAlchemyError as error:
        message = "the database is unreachable"
        log.warning("not ready: %s", error)
    except ServiceError as error:
        message = error.message
    metrics.DATABASE_UP.set(1 if database else 0)
    body = Readiness(
        status="ready" if database and model else "not_ready",
        database=database,
        model=model,
        message=message,
    )
    return JSONResponse(body.model_dump(), status_code=200 if body.status == "ready" else 503)


@router.get(
    "/metrics",
    operation_id="getMetrics",
    response_class=Response,
    responses={200: {"content": {CONTENT_TYPE_LATEST: {}}, "description": "Prometheus text"}},
)
def prometheus_metrics(_: MetricsReader, runtime: RuntimeDep) -> Response:
    """Prometheus metrics: turn latency, retrain durations, active model version (researcher)."""
    try:
        with runtime.read_sessionmaker() as session:
            active = ModelVersionRepository(session).active_id()
        metrics.ACTIVE_MODEL_VERSION.set(active or 0)
        metrics.DATABASE_UP.set(1)
    except SQLAlchemyError:
        metrics.DATABASE_UP.set(0)
    loaded = runtime.models.peek()
    metrics.LOADED_MODEL_VERSION.set(loaded.version_id if loaded is not None else 0)
    return Response(generate_latest(REGISTRY), media_type=CONTENT_TYPE_LATEST)
