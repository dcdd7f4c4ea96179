"""Every query on model versions and the active-model pointer."""

from __future__ import annotations

from sqlalchemy import select
from sqlalchemy.orm import Session

from ozmimic.db.advisory import SEED_LOCK, lock_until_commit
from ozmimic.db.base import utcnow
from ozmimic.orm import ActiveModel, ModelVersion

# Built once: every turn asks it.
_ACTIVE_ID = select(ActiveModel.model_version_id).where(ActiveModel.id == 1)


class ModelVersionRepository:
    def __init__(self, session: Session) -> None:
        self.session = session

    def lock_for_seeding(self) -> None:
        """Serialise first-start seeding across processes until this transaction ends."""
        lock_until_commit(self.session, SEED_LOCK)

    def active_id(self) -> int | None:
        return self.session.scalar(_ACTIVE_ID)

    def get(self, version_id: int) -> ModelVersion | None:
        return self.session.get(ModelVersion, version_id)

    def list(self) -> list[ModelVersion]:
        return list(self.session.scalars(select(ModelVersion).order_by(ModelVersion.id)))

    def count(self) -> int:
        return len(self.session.scalars(select(ModelVersion.id)).all())

    def add(self, version: ModelVersion) -> ModelVersion:
        self.session.add(version)
        self.session.flush()
        return version

    def set_active(self, version_id: int, actor: str) -> None:
        pointer = self.session.get(ActiveModel, 1)
        if pointer is None:
            self.session.add(ActiveModel(id=1, model_version_id=version_id, activated_by=actor))
        else:
            pointer.model_version_id = version_id
            pointer.activated_by = actor
            pointer.activated_at = utcnow()
        self.session.flush()
