from __future__ import annotations

from datetime import datetime
from typing import Any

from sqlalchemy import JSON, DateTime, ForeignKey, Index, Integer, String
from sqlalchemy.orm import Mapped, mapped_column

from ozmimic.db.base import Base, utcnow


class AnnotationEvent(Base):
    """One reviewer change, append-only: a label, an exclusion, a tag; never updated.

    `old_value`/`old_by`/`old_at` keep what was there before (for a label, also the
    wizard's original label and when it was given), so no review step destroys data.
    `turn` is null for changes to the whole dialog.
    """

    __tablename__ = "annotation_events"
    __table_args__ = (
        Index("ix_annotation_events_dialog_turn", "dialog_id", "turn", "id"),
        Index("ix_annotation_events_actor", "actor", "field"),
        Index("ix_annotation_events_old_by", "old_by", "field"),
    )

    id: Mapped[int] = mapped_column(Integer, primary_key=True)
    dialog_id: Mapped[int] = mapped_column(ForeignKey("dialogs.id", ondelete="CASCADE"))
    turn: Mapped[int | None] = mapped_column(Integer, nullable=True)
    field: Mapped[str] = mapped_column(String(32))
    old_value: Mapped[Any] = mapped_column(JSON, nullable=True)
    new_value: Mapped[Any] = mapped_column(JSON, nullable=True)
    old_by: Mapped[str | None] = mapped_column(String(128), nullable=True)
    old_at: Mapped[datetime | None] = mapped_column(DateTime(timezone=True), nullable=True)
    actor: Mapped[str] = mapped_column(String(128))
    at: Mapped[datetime] = mapped_column(DateTime(timezone=True), default=utcnow)
    reason: Mapped[str | None] = mapped_column(String(512), nullable=True)
