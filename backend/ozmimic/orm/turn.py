from __future__ import annotations

from datetime import datetime
from typing import Any

from sqlalchemy import (
    JSON,
    Boolean,
    DateTime,
    Float,
    ForeignKey,
    Integer,
    String,
    UniqueConstraint,
)
from sqlalchemy.orm import Mapped, mapped_column
from sqlalchemy.sql.expression import false

from ozmimic.db.base import Base, utcnow


class Turn(Base):
    """Turn t of a dialog: act a_t decided from b_{t-1}, observation o_t, resulting belief b_t.

    The row is created when the turn becomes current (act still undecided).
    """

    __tablename__ = "turns"
    __table_args__ = (UniqueConstraint("dialog_id", "turn"),)

    id: Mapped[int] = mapped_column(Integer, primary_key=True)
    dialog_id: Mapped[int] = mapped_column(ForeignKey("dialogs.id", ondelete="CASCADE"))
    turn: Mapped[int] = mapped_column(Integer)
    opened_at: Mapped[datetime] = mapped_column(DateTime(timezone=True), default=utcnow)
    model_version_id: Mapped[int | None] = mapped_column(
        ForeignKey("model_versions.id"), nullable=True
    )
    # φ(b_{t-1}) and the policy's view of it, fixed when the turn opened.
    features: Mapped[list[float] | None] = mapped_column(JSON, nullable=True)
    suggestion: Mapped[dict[str, Any] | None] = mapped_column(JSON, nullable=True)
    # dagger: the β coin (seeded by dialog and turn) and whether the teacher acts.
    beta_coin: Mapped[float | None] = mapped_column(Float, nullable=True)
    teacher_turn: Mapped[bool | None] = mapped_column(Boolean, nullable=True)
    act: Mapped[str | None] = mapped_column(String(64), nullable=True)
    summary_act: Mapped[int | None] = mapped_column(Integer, nullable=True)
    speech_act: Mapped[str | None] = mapped_column(String(512), nullable=True)
    source: Mapped[str | None] = mapped_column(String(16), nullable=True)
    # The mode in force when the act was decided, and who decided it (migration 0007):
    # wizard | accept | deadline | policy | coin. Only wizard and accept are labels.
    mode: Mapped[str | None] = mapped_column(String(16), nullable=True)
    provenance: Mapped[str | None] = mapped_column(String(16), nullable=True)
    # supervised: the proposal commits at this deadline unless decided or held first.
    proposal_deadline: Mapped[datetime | None] = mapped_column(
        DateTime(timezone=True), nullable=True, index=True
    )
    held: Mapped[bool] = mapped_column(Boolean, default=False, server_default=false())
    confidence: Mapped[float | None] = mapped_column(Float, nullable=True)
    decided_by: Mapped[str | None] = mapped_column(String(128), nullable=True)
    decided_at: Mapped[datetime | None] = mapped_column(DateTime(timezone=True), nullable=True)
    decision_latency_ms: Mapped[float | None] = mapped_column(Float, nullable=True)
    label: Mapped[str | None] = mapped_column(String(64), nullable=True)
    label_by: Mapped[str | None] = mapped_column(String(128), nullable=True)
    label_at: Mapped[datetime | None] = mapped_column(DateTime(timezone=True), nullable=True)
    label_reason: Mapped[str | None] = mapped_column(String(512), nullable=True)
    excluded: Mapped[bool] = mapped_column(Boolean, default=False)
    observation: Mapped[dict[str, Any] | None] = mapped_column(JSON, nullable=True)
    observed_at: Mapped[datetime | None] = mapped_column(DateTime(timezone=True), nullable=True)
    belief_state: Mapped[dict[str, Any] | None] = mapped_column(JSON, nullable=True)
    marginals: Mapped[dict[str, Any] | None] = mapped_column(JSON, nullable=True)
