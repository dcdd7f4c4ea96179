"""/api/v1/models: versions, the active model, activation, retraining."""

from __future__ import annotations

from typing import Annotated

from fastapi import APIRouter, Path
from starlette.concurrency import run_in_threadpool

from ozmimic.auth.deps import Admins, People
from ozmimic.db.session import SessionDep
from ozmimic.models_registry import service
from ozmimic.models_registry.schemas import (
    ActiveModelInfo,
    ModelExport,
    ModelVersionInfo,
    RetrainRequest,
    RetrainResponse,
)
from ozmimic.runtime import RuntimeDep

router = APIRouter(prefix="/api/v1/models", tags=["models"])
VersionId = Annotated[int, Path(ge=1, le=2**31 - 1)]


@router.get("", operation_id="listModels", response_model=list[ModelVersionInfo])
def list_models(_: People, session: SessionDep) -> list[ModelVersionInfo]:
    """Every stored version with its metrics (wizard, researcher)."""
    return service.list_versions(session)


@router.get("/active", operation_id="getActiveModel", response_model=ActiveModelInfo)
def get_active_model(_: People, session: SessionDep, runtime: RuntimeDep) -> ActiveModelInfo:
    """The active θ as pgmpy TabularCPDs and its policy's summary (wizard, researcher)."""
    return service.active_info(session, runtime)


@router.get("/{version_id}/export", operation_id="exportModel", response_model=ModelExport)
def export_model(version_id: VersionId, _: People, session: SessionDep) -> ModelExport:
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
    principal: Admins, runtime: RuntimeDep, body: RetrainRequest | None = None
) -> RetrainResponse:
    """EM + policy on the last H ended dialogs; returns once stored (and active) (admin)."""
    body = body or RetrainRequest()

    def work() -> RetrainResponse:
        with service.retrain_lock(runtime):
            base_id, result, seconds, n_dialogs = service.run_retrain(
                runtime, body.horizon, body.learn_model
            )
            # The write is a short transaction of its own, after the long computation.
            with runtime.sessionmaker.begin() as session:
                info = service.store_retrained(
                    session, runtime, base_id, result, n_dialogs, principal.label, body.activate
                )
        return RetrainResponse(version=info, activated=body.activate, seconds=seconds)

    return await run_in_threadpool(work)
