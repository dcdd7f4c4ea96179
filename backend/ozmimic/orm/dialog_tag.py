from __future__ import annotations

from datetime import datetime

from sqlalchemy import DateTime, ForeignKey, Index, Integer, String, UniqueConstraint
from sqlalchemy.orm import Mapped, mapped_column

from ozmimic.db.base import Base, utcnow


class DialogTag(Base):
    """A researcher's tag on a dialog (e.g. its user type or a ground-truth subset name).

    Adding and removing a tag are also recorded as annotation events.
    """

    __tablename__ = "dialog_tags"
    __table_args__ = (
        UniqueConstraint("dialog_id", "tag"),
        # The browser's tag filter walks dialogs newest first within one tag.
        Index("ix_dialog_tags_tag_dialog", "tag", "dialog_id"),
    )

    id: Mapped[int] = mapped_column(Integer, primary_key=True)
    dialog_id: Mapped[int] = mapped_column(ForeignKey("dialogs.id", ondelete="CASCADE"))
    tag: Mapped[str] = mapped_column(String(64))
    created_by: Mapped[str] = mapped_column(String(128))
    created_at: Mapped[datetime] = mapped_column(DateTime(timezone=True), default=utcnow)
