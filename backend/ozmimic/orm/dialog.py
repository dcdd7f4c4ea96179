from __future__ import annotations

from datetime import datetime
from typing import Any

from sqlalchemy import JSON, Boolean, DateTime, Float, ForeignKey, Integer, String, false
from sqlalchemy.orm import Mapped, mapped_column

from ozmimic.db.base import Base, utcnow


class Dialog(Base):
    """One robot-visitor conversation; ``belief`` is b_{current_turn-1}, the filter's state."""

    __tablename__ = "dialogs"

    id: Mapped[int] = mapped_column(Integer, primary_key=True)
    robot: Mapped[str] = mapped_column(String(128), index=True)
    mode: Mapped[str] = mapped_column(String(16))
    beta: Mapped[float] = mapped_column(Float)
    exhibit: Mapped[str | None] = mapped_column(String(256), nullable=True)
    meta: Mapped[dict[str, Any]] = mapped_column("metadata", JSON, default=dict)
    status: Mapped[str] = mapped_column(String(16), default="open", index=True)
    current_turn: Mapped[int] = mapped_column(Integer, default=1)
    belief: Mapped[dict[str, Any]] = mapped_column(JSON)
    # Marginals of `belief`, so reading a dialog never reruns the filter.
    marginals: Mapped[dict[str, Any]] = mapped_column(JSON)
    seed: Mapped[int] = mapped_column(Integer)
    model_version_id: Mapped[int | None] = mapped_column(
        ForeignKey("model_versions.id"), nullable=True
    )
    created_by: Mapped[str] = mapped_column(String(128))
    created_at: Mapped[datetime] = mapped_column(DateTime(timezone=True), default=utcnow)
    ended_at: Mapped[datetime | None] = mapped_column(DateTime(timezone=True), nullable=True)
    # The robot's last request on this dialog (or its opening): silent too long is stale.
    last_activity_at: Mapped[datetime | None] = mapped_column(
        DateTime(timezone=True), nullable=True
    )
    # When the stale scan announced it (dialog.stale); cleared by the robot's next request.
    stale_at: Mapped[datetime | None] = mapped_column(DateTime(timezone=True), nullable=True)
    end_reason: Mapped[str | None] = mapped_column(String(32), nullable=True)
    # Set in the research workbench: retraining leaves the whole dialog out (EM and policy).
    excluded: Mapped[bool] = mapped_column(Boolean, default=False, server_default=false())
    # sha256 of the JSONL record it was imported from: the same record is never stored twice.
    import_digest: Mapped[str | None] = mapped_column(
        String(64), nullable=True, unique=True, index=True
    )
