from __future__ import annotations

from datetime import datetime

from sqlalchemy import CheckConstraint, DateTime, ForeignKey, Integer, String
from sqlalchemy.orm import Mapped, mapped_column

from ozmimic.db.base import Base, utcnow


class ApiToken(Base):
    """A bearer token; only its sha256 is stored.

    Every token has an owner: a robot token belongs to its robot (``robot``, no user); any
    other token to a person (``user_id``), acts with at most that person's role and dies
    with them (disabled, deleted, or their role lowered).
    """

    __tablename__ = "api_tokens"
    __table_args__ = (CheckConstraint("(role = 'robot') = (user_id IS NULL)", name="owner"),)

    id: Mapped[int] = mapped_column(Integer, primary_key=True)
    name: Mapped[str] = mapped_column(String(128))
    role: Mapped[str] = mapped_column(String(16))
    robot: Mapped[str | None] = mapped_column(String(128), nullable=True)
    token_hash: Mapped[str] = mapped_column(String(64), unique=True)
    prefix: Mapped[str] = mapped_column(String(16))
    user_id: Mapped[int | None] = mapped_column(
        ForeignKey("users.id", ondelete="CASCADE"), nullable=True, index=True
    )
    # Who made it (an audit actor such as "admin:ada" or "cli"); the owner may differ.
    created_by: Mapped[str | None] = mapped_column(String(128), nullable=True)
    created_at: Mapped[datetime] = mapped_column(DateTime(timezone=True), default=utcnow)
    last_used_at: Mapped[datetime | None] = mapped_column(DateTime(timezone=True), nullable=True)
    revoked_at: Mapped[datetime | None] = mapped_column(DateTime(timezone=True), nullable=True)
