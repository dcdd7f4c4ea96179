"""/api/v1/models: versions, the active model, activation, retraining."""

from __future__ import annotations

from typing import Annotated

from fastapi import APIRouter, Path, Request
from starlette.concurrency import run_in_threadpool

from ozmimic.app.runtime import RuntimeDep
from ozmimic.auth.deps import Admins, People
from ozmimic.db.session import ReadSessionDep, SessionDep, UnitOfWorkRoute
from ozmimic.registry import service
from ozmimic.registry.schemas import (
    ActiveModelInfo,
    ModelExport,
    ModelVersionInfo,
    RetrainRequest,
    RetrainResponse,
)

router = APIRouter(prefix="/api/v1/models", tags=["models"], route_class=UnitOfWorkRoute)
VersionId = Annotated[int, Path(ge=1, le=2**31 - 1)]


@router.get("", operation_id="listModels", response_model=list[ModelVersionInfo])
def list_models(_: People, session: ReadSessionDep) -> list[ModelVersionInfo]:
    """Every stored version with its metrics (wizard, researcher)."""
    return service.list_versions(session)


@router.get("/active", operation_id="getActiveModel", response_model=ActiveModelInfo)
def get_active_model(_: People, session: ReadSessionDep, runtime: RuntimeDep) -> ActiveModelInfo:
    """The active θ as pgmpy TabularCPDs and its policy's summary (wizard, researcher)."""
    return service.active_info(session, runtime)


@router.get("/{version_id}/export", operation_id="exportModel", response_model=ModelExport)
def export_model(version_id: VersionId, _: People, session: ReadSessionDep) -> ModelExport:
    """θ and the policy exactly as stored (wizard, researcher)."""
    return service.export_version(session, version_id)


@router.post(
    "/{version_id}/activate", operation_id="activateModel", response_model=ModelVersionInfo
)
def activate_model(
    version_id: VersionId, principal: Admins, session: SessionDep, runtime: RuntimeDep
) -> ModelVersionInfo:
    """Make a version active at once, e.g. to roll back (admin)."""
    return service.activate(session, runtime, version_id, principal.label)


@router.post("/retrain", operation_id="retrainModel", response_model=RetrainResponse)
async def retrain_model(
    principal: Admins, runtime: RuntimeDep, request: Request, body: RetrainRequest | None = None
) -> RetrainResponse:
    """EM + policy on the last H ended dialogs, gated on held-out teacher data; returns once
    stored (and, if it passed the gate, active). 409 when busy or short of data (admin)."""
    from ozmimic.retraining import RetrainJob

    body = body or RetrainRequest()
    executor = request.app.state.background.executor
    job = RetrainJob(
        trigger=f"api:{principal.label}",
        actor=principal.label,
        horizon=body.horizon,
        learn_model=body.learn_model,
        activate=body.activate,
    )
    # The retrain runs in the retrain process (or a worker thread), never on this loop.
    outcome = await run_in_threadpool(executor.run, job)
    return await run_in_threadpool(service.retrain_response, runtime, outcome)
