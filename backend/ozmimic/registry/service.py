"""Model versions: the hand-crafted seed, listing, export and activation."""

from __future__ import annotations

from sqlalchemy.orm import Session

from ozmimic.auth.repository import AuditRepository
from ozmimic.db.session import on_commit
from ozmimic.domain import Domain
from ozmimic.errors import Conflict, NotFound
from ozmimic.orm import ModelVersion
from ozmimic.registry.repository import ModelVersionRepository
from ozmimic.registry.runtime import RegistryRuntime
from ozmimic.registry.schemas import (
    ActiveModelInfo,
    ModelExport,
    ModelVersionInfo,
    PolicySummary,
    TabularCpdInfo,
)


def ensure_handcrafted_model(session: Session, domain: Domain) -> bool:
    """On first start, store the domain's hand-crafted θ as version 1 and activate it."""
    from ozmimic.belief import DialogModel

    versions = ModelVersionRepository(session)
    versions.lock_for_seeding()
    if versions.active_id() is not None:
        return False
    version = versions.add(
        ModelVersion(
            domain=domain.name,
            source="handcrafted",
            theta=DialogModel.from_domain(domain).to_dict(),
            policy=None,
            metrics={},
            n_dialogs=0,
            note="hand-crafted parameters of the domain file",
            created_by="system",
        )
    )
    versions.set_active(version.id, "system")
    return True


def version_info(version: ModelVersion, active_id: int | None) -> ModelVersionInfo:
    return ModelVersionInfo(
        id=version.id,
        domain=version.domain,
        source=version.source,
        parent_id=version.parent_id,
        active=version.id == active_id,
        has_policy=version.policy is not None,
        n_dialogs=version.n_dialogs,
        metrics=version.metrics,
        note=version.note,
        created_by=version.created_by,
        created_at=version.created_at,
        trigger=version.trigger,
        data_window=version.data_window,
        timings=version.timings,
        gate=version.gate,
        iteration=version.iteration,
        dagger_beta=version.dagger_beta,
    )


def list_versions(session: Session) -> list[ModelVersionInfo]:
    versions = ModelVersionRepository(session)
    active_id = versions.active_id()
    return [version_info(v, active_id) for v in versions.list()]


def _get(session: Session, version_id: int) -> ModelVersion:
    version = ModelVersionRepository(session).get(version_id)
    if version is None:
        raise NotFound(f"no model version {version_id}", field="version_id")
    return version


def describe_version(session: Session, version_id: int) -> ModelVersionInfo:
    """One stored version as the API answers it (404 when there is none)."""
    return version_info(_get(session, version_id), ModelVersionRepository(session).active_id())


def active_info(session: Session, runtime: RegistryRuntime) -> ActiveModelInfo:
    loaded = runtime.models.get(session)
    row = _get(session, loaded.version_id)
    policy = None
    if row.policy is not None:
        policy = PolicySummary(
            estimator=row.policy.get("estimator_"),
            classes=list(row.policy.get("classes", [])),
            n_features=row.policy.get("n_features"),
            cv_scores=dict(row.policy.get("cv_scores") or {}),
        )
    return ActiveModelInfo(
        version=version_info(row, loaded.version_id),
        cpds=[TabularCpdInfo(**cpd) for cpd in loaded.model.tabular_cpds()],
        policy=policy,
    )


def export_version(session: Session, version_id: int) -> ModelExport:
    row = _get(session, version_id)
    active_id = ModelVersionRepository(session).active_id()
    return ModelExport(version=version_info(row, active_id), theta=row.theta, policy=row.policy)


def activate(
    session: Session, runtime: RegistryRuntime, version_id: int, actor: str
) -> ModelVersionInfo:
    row = _get(session, version_id)
    if row.domain != runtime.domain.name:
        raise Conflict(
            f"version {version_id} is for domain {row.domain!r}, not {runtime.domain.name!r}",
            field="version_id",
        )
    versions = ModelVersionRepository(session)
    previous = versions.active_id()
    versions.set_active(version_id, actor)
    AuditRepository(session).record(
        actor, "model.activate", f"model:{version_id}", previous=previous
    )
    bus, models, sessions = runtime.bus, runtime.models, runtime.read_sessionmaker

    def announce() -> None:
        models.reload(sessions)
        bus.publish("model.activated", version_id=version_id, previous=previous)

    on_commit(session, announce)
    return version_info(row, version_id)
