from __future__ import annotations

from datetime import datetime
from typing import Any

from sqlalchemy import JSON, DateTime, Float, ForeignKey, Integer, String
from sqlalchemy.orm import Mapped, mapped_column

from ozmimic.db.base import Base, utcnow


class ModelVersion(Base):
    """A stored θ (DialogModel.to_dict) with, once trained, its policy (ImitationPolicy.to_dict)."""

    __tablename__ = "model_versions"

    id: Mapped[int] = mapped_column(Integer, primary_key=True)
    domain: Mapped[str] = mapped_column(String(64))
    source: Mapped[str] = mapped_column(String(32))
    parent_id: Mapped[int | None] = mapped_column(ForeignKey("model_versions.id"), nullable=True)
    theta: Mapped[dict[str, Any]] = mapped_column(JSON)
    policy: Mapped[dict[str, Any] | None] = mapped_column(JSON, nullable=True)
    metrics: Mapped[dict[str, Any]] = mapped_column(JSON, default=dict)
    n_dialogs: Mapped[int] = mapped_column(Integer, default=0)
    note: Mapped[str | None] = mapped_column(String(512), nullable=True)
    created_by: Mapped[str] = mapped_column(String(128))
    created_at: Mapped[datetime] = mapped_column(DateTime(timezone=True), default=utcnow)
    # Lifelong learning (ozmimic.retraining); NULL on hand-crafted and imported versions.
    # What started the retrain: "dialogs:E", "interval:N", "api:<who>", "cli".
    trigger: Mapped[str | None] = mapped_column(String(128), nullable=True)
    # The data window: ids of the ended dialogs the version was learned from, oldest first.
    data_window: Mapped[list[int] | None] = mapped_column(JSON, nullable=True)
    timings: Mapped[dict[str, Any] | None] = mapped_column(JSON, nullable=True)
    # The activation gate on held-out teacher data: decision, reason, both accuracies.
    gate: Mapped[dict[str, Any] | None] = mapped_column(JSON, nullable=True)
    # Retrain iteration i of Algorithm 1 and the β_i its dagger dialogs are opened with.
    iteration: Mapped[int | None] = mapped_column(Integer, nullable=True)
    dagger_beta: Mapped[float | None] = mapped_column(Float, nullable=True)
    # Ended dialogs in the database when the window was read: the "every E dialogs" watermark.
    ended_total: Mapped[int | None] = mapped_column(Integer, nullable=True)
