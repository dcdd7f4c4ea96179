"""/api/v1/models: versions, the active model, activation.

POST /api/v1/models/retrain is `ozmimic.retraining.router`'s: the retrain is that package's.
"""

from __future__ import annotations

from typing import Annotated

from fastapi import APIRouter, Path

from ozmimic.auth.deps import Admins, People
from ozmimic.db.session import ReadSessionDep, SessionDep, UnitOfWorkRoute
from ozmimic.registry import service
from ozmimic.registry.runtime import RuntimeDep
from ozmimic.registry.schemas import (
    ActiveModelInfo,
    ModelExport,
    ModelVersionInfo,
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
