"""Model versions: the hand-crafted seed, activation, and retraining on recorded dialogs."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

from sqlalchemy.orm import Session

from ozmimic.app.runtime import Runtime
from ozmimic.auth.repository import AuditRepository
from ozmimic.db.session import on_commit
from ozmimic.dialogs.codec import evidence_fields as evidence_dict  # noqa: F401 (its old home)
from ozmimic.dialogs.codec import evidence_of
from ozmimic.domain import Domain
from ozmimic.errors import Conflict, NotFound
from ozmimic.orm import Dialog, ModelVersion, Turn
from ozmimic.registry.repository import ModelVersionRepository
from ozmimic.registry.schemas import (
    ActiveModelInfo,
    ModelExport,
    ModelVersionInfo,
    PolicySummary,
    RetrainResponse,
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
    bus, models, sessions = runtime.bus, runtime.models, runtime.read_sessionmaker

    def announce() -> None:
        models.reload(sessions)
        bus.publish("model.activated", version_id=version_id, previous=previous)

    on_commit(session, announce)
    return version_info(row, version_id)


def is_teaching_dialog(dialog: Dialog) -> bool:
    """A dialog whose visitor was sampled from θ (the console's teaching mode, paper
    section 4 step 3): its labels teach the classifier, but its observations are θ's
    own, so it neither informs EM nor measures how well a policy does with people."""
    meta = dialog.meta or {}
    return bool(meta.get("teaching")) or meta.get("user_type") == "model"


def labeled_dialog(turns: Sequence[Turn]) -> Any:
    """One dialog's reported turns, in order, as a LabeledDialog.

    A turn counts once its act is decided and its observation reported, even an empty
    one (nothing heard, nothing seen: still a turn of the dialog, so the acts after it
    keep their places). Each turn carries the φ its wizard saw (``Turn.features``).
    """
    import numpy as np

    from ozmimic.learning.dataset import LabeledDialog

    observed = [t for t in sorted(turns, key=lambda t: t.turn) if is_reported(t)]
    return LabeledDialog(
        acts=[str(t.act) for t in observed],
        evidence=[evidence_of(t.observation) for t in observed],
        labels=[t.label for t in observed],
        excluded=[bool(t.excluded) for t in observed],
        shown=[
            None if t.features is None else np.asarray(t.features, dtype=np.float64)
            for t in observed
        ],
    )


def is_reported(turn: Turn) -> bool:
    """The turn's act is decided and its observation reported (``{}`` when empty)."""
    return turn.act is not None and turn.observation is not None


def labeled_dialogs(dialogs: Sequence[Dialog], turns: Sequence[Turn]) -> list[Any]:
    """Recorded dialogs as the learning package's LabeledDialog (reported turns only);
    dialogs with no reported turn are left out."""
    by_dialog: dict[int, list[Turn]] = {}
    for turn in turns:
        if is_reported(turn):
            by_dialog.setdefault(turn.dialog_id, []).append(turn)
    return [labeled_dialog(by_dialog[d.id]) for d in dialogs if d.id in by_dialog]


def retrain_response(runtime: Runtime, outcome: Any) -> RetrainResponse:
    """A finished retrain (``ozmimic.retraining.RetrainOutcome``) as the API answers it.

    The retrain itself runs in ``ozmimic.retraining`` (lock, window, gate, one-transaction
    store); a retrain that stored nothing is a 409 naming why.
    """
    if outcome.version_id is None:
        raise Conflict(outcome.reason, status=outcome.status)
    with runtime.read_sessionmaker() as session:
        row = _get(session, outcome.version_id)
        info = version_info(row, ModelVersionRepository(session).active_id())
    return RetrainResponse(
        version=info,
        activated=outcome.status == "activated",
        seconds=outcome.seconds,
        reason=outcome.reason,
    )
