"""Model versions: the hand-crafted seed, activation, and retraining on recorded dialogs."""

from __future__ import annotations

import time
from collections.abc import Iterator
from contextlib import contextmanager
from typing import Any

from sqlalchemy import text
from sqlalchemy.orm import Session

from ozmimic.auth.repository import AuditRepository
from ozmimic.db.session import on_commit
from ozmimic.dialogs.repository import DialogRepository
from ozmimic.domain import Domain
from ozmimic.errors import Conflict, NotFound
from ozmimic.models import Dialog, ModelVersion, Turn
from ozmimic.models_registry.repository import ModelVersionRepository
from ozmimic.models_registry.schemas import (
    ActiveModelInfo,
    ModelExport,
    ModelVersionInfo,
    PolicySummary,
    TabularCpdInfo,
)
from ozmimic.ops.metrics import observe_retrain
from ozmimic.runtime import Runtime

RETRAIN_ADVISORY_LOCK = 0x6F7A6D69  # "ozmi": one retrain at a time across replicas


def ensure_handcrafted_model(session: Session, domain: Domain) -> bool:
    """On first start, store the domain's hand-crafted θ as version 1 and activate it."""
    from ozmimic.belief import DialogModel

    versions = ModelVersionRepository(session)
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


def active_info(session: Session, runtime: Runtime) -> ActiveModelInfo:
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


def activate(session: Session, runtime: Runtime, version_id: int, actor: str) -> ModelVersionInfo:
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
    bus = runtime.bus
    on_commit(
        session,
        lambda: bus.publish("model.activated", version_id=version_id, previous=previous),
    )
    return version_info(row, version_id)


def evidence_dict(observation: dict[str, Any] | None) -> dict[str, Any]:
    """The stored robot observation in ``Evidence.from_dict`` form."""
    if not observation:
        return {}
    data = {
        k: v for k, v in observation.items() if k in {"user_act", "attention", "o_more", "o_quest"}
    }
    if isinstance(data.get("user_act"), list):
        data["user_act"] = {item["act"]: item["p"] for item in data["user_act"]}
    return data


def labeled_dialogs(dialogs: list[Dialog], turns: list[Turn]) -> list[Any]:
    """Recorded dialogs as the learning package's LabeledDialog (observed turns only)."""
    from ozmimic.belief import Evidence
    from ozmimic.learning.dataset import LabeledDialog

    by_dialog: dict[int, list[Turn]] = {}
    for turn in turns:
        if turn.act is not None and turn.observation is not None:
            by_dialog.setdefault(turn.dialog_id, []).append(turn)
    result = []
    for dialog in dialogs:
        observed = by_dialog.get(dialog.id, [])
        if not observed:
            continue
        result.append(
            LabeledDialog(
                acts=[t.act for t in observed],  # type: ignore[misc]
                evidence=[Evidence.from_dict(evidence_dict(t.observation)) for t in observed],
                labels=[t.label for t in observed],
                excluded=[bool(t.excluded) for t in observed],
            )
        )
    return result


@contextmanager
def retrain_lock(runtime: Runtime) -> Iterator[None]:
    """One retrain per process, and on PostgreSQL one across replicas (advisory lock)."""
    if not runtime.retrain_lock.acquire(blocking=False):
        raise Conflict("a retrain is already running; wait for it to finish")
    try:
        if runtime.engine.dialect.name == "postgresql":
            with runtime.engine.connect() as connection:
                got = connection.scalar(
                    text("SELECT pg_try_advisory_lock(:key)"), {"key": RETRAIN_ADVISORY_LOCK}
                )
                connection.commit()
                if not got:
                    raise Conflict("another replica is retraining; wait for it to finish")
                try:
                    yield
                finally:
                    connection.execute(
                        text("SELECT pg_advisory_unlock(:key)"), {"key": RETRAIN_ADVISORY_LOCK}
                    )
                    connection.commit()
        else:
            yield
    finally:
        runtime.retrain_lock.release()


def run_retrain(
    runtime: Runtime, horizon: int | None, learn_model: bool = True
) -> tuple[int, Any, float, int]:
    """Train outside any write transaction; returns (base id, result, seconds, n dialogs).

    Stored turns are only read: retraining never alters recorded data.
    """
    from ozmimic.learning.retrain import NotEnoughDataError, RetrainConfig, retrain

    horizon = horizon or runtime.settings.retrain_horizon
    started = time.perf_counter()
    with runtime.read_sessionmaker() as session:
        loaded = runtime.models.get(session)
        repository = DialogRepository(session)
        dialogs = repository.last_ended(horizon)
        turns = repository.turns_of([d.id for d in dialogs])
        data = labeled_dialogs(dialogs, turns)
    if not data:
        raise Conflict("no ended dialog with observed turns to learn from yet")
    outcome = "error"
    try:
        result = retrain(
            data, loaded.model, RetrainConfig(horizon=horizon, learn_model=learn_model)
        )
        outcome = "ok"
    except NotEnoughDataError as error:
        outcome = "not_enough_data"
        raise Conflict(f"not enough labeled turns to train a policy: {error}") from error
    finally:
        observe_retrain(time.perf_counter() - started, outcome)
    return loaded.version_id, result, time.perf_counter() - started, len(data)


def store_retrained(
    session: Session,
    runtime: Runtime,
    base_id: int,
    result: Any,
    n_dialogs: int,
    actor: str,
    activate_it: bool,
) -> ModelVersionInfo:
    versions = ModelVersionRepository(session)
    version = versions.add(
        ModelVersion(
            domain=runtime.domain.name,
            source="retrain",
            parent_id=base_id,
            theta=result.model.to_dict(),
            policy=result.policy.to_dict(),
            metrics=_json_safe(result.metrics),
            n_dialogs=n_dialogs,
            note=None,
            created_by=actor,
        )
    )
    AuditRepository(session).record(actor, "model.retrain", f"model:{version.id}", base=base_id)
    if activate_it:
        return activate(session, runtime, version.id, actor)
    return version_info(version, versions.active_id())


def _json_safe(value: Any) -> Any:
    if isinstance(value, dict):
        return {str(k): _json_safe(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_json_safe(v) for v in value]
    if hasattr(value, "item"):
        return value.item()
    return value
