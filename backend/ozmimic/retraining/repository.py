"""Every query the retrain job and its scheduler make."""

from __future__ import annotations

from sqlalchemy import func, select
from sqlalchemy.orm import Session

from ozmimic.orm import Dialog, ModelVersion, Turn


def _usable_dialogs() -> list[object]:
    conditions: list[object] = [Dialog.status == "ended"]
    # The review workbench can leave a whole dialog out of retraining.
    excluded = getattr(Dialog, "excluded", None)
    if excluded is not None:
        conditions.append(excluded.is_not(True))
    return conditions


class RetrainRepository:
    def __init__(self, session: Session) -> None:
        self.session = session

    def ended_total(self) -> int:
        """Ended dialogs so far (excluded ones too: they still count as finished)."""
        count = self.session.scalar(
            select(func.count()).select_from(Dialog).where(Dialog.status == "ended")
        )
        return int(count or 0)

    def last_watermark(self) -> int:
        """``ended_total`` of the newest retrained version (stored or activated), else 0."""
        value = self.session.scalar(
            select(ModelVersion.ended_total)
            .where(ModelVersion.ended_total.is_not(None))
            .order_by(ModelVersion.id.desc())
            .limit(1)
        )
        return int(value or 0)

    def retrain_count(self) -> int:
        count = self.session.scalar(
            select(func.count()).select_from(ModelVersion).where(ModelVersion.source == "retrain")
        )
        return int(count or 0)

    def base_version(self) -> ModelVersion | None:
        """θ_0 for EM: the first hand-crafted or imported version, so θ_{i+1} depends on the
        window alone (Algorithm 1), not on a chain of earlier estimates."""
        return self.session.scalar(
            select(ModelVersion)
            .where(ModelVersion.source.in_(("handcrafted", "import")))
            .order_by(ModelVersion.id)
            .limit(1)
        )

    def window(self, horizon: int) -> list[Dialog]:
        """The last H ended (not excluded) dialogs, oldest first, by the time they ended."""
        query = (
            select(Dialog)
            .where(*_usable_dialogs())  # type: ignore[arg-type]
            .order_by(Dialog.ended_at.desc(), Dialog.id.desc())
            .limit(horizon)
        )
        return list(reversed(list(self.session.scalars(query))))

    def observed_turns(self, dialog_ids: list[int]) -> list[Turn]:
        if not dialog_ids:
            return []
        query = (
            select(Turn)
            .where(Turn.dialog_id.in_(dialog_ids), Turn.act.is_not(None))
            .order_by(Turn.dialog_id, Turn.turn)
        )
        return list(self.session.scalars(query))
