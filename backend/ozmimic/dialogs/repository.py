"""Every query of the dialog area."""

from __future__ import annotations

from typing import Any

from sqlalchemy import select, update
from sqlalchemy.orm import Session

from ozmimic.models import Dialog, IdempotencyKey, Turn


class DialogRepository:
    def __init__(self, session: Session) -> None:
        self.session = session

    def get(self, dialog_id: int, *, lock: bool = False) -> Dialog | None:
        query = select(Dialog).where(Dialog.id == dialog_id)
        if lock:
            # PostgreSQL: serialise writers of one dialog. SQLite: BEGIN IMMEDIATE already did.
            query = query.with_for_update()
        return self.session.scalar(query)

    def add(self, dialog: Dialog) -> Dialog:
        self.session.add(dialog)
        self.session.flush()
        return dialog

    def add_turn(self, turn: Turn) -> Turn:
        self.session.add(turn)
        self.session.flush()
        return turn

    def turn(self, dialog_id: int, turn: int) -> Turn | None:
        return self.session.scalar(
            select(Turn).where(Turn.dialog_id == dialog_id, Turn.turn == turn)
        )

    def turns(self, dialog_id: int) -> list[Turn]:
        query = select(Turn).where(Turn.dialog_id == dialog_id).order_by(Turn.turn)
        return list(self.session.scalars(query))

    def turns_of(self, dialog_ids: list[int]) -> list[Turn]:
        if not dialog_ids:
            return []
        query = (
            select(Turn).where(Turn.dialog_id.in_(dialog_ids)).order_by(Turn.dialog_id, Turn.turn)
        )
        return list(self.session.scalars(query))

    def advance(self, dialog_id: int, from_turn: int, **values: Any) -> bool:
        """Compare-and-set on the current turn: False if another request moved it first."""
        result = self.session.execute(
            update(Dialog)
            .where(
                Dialog.id == dialog_id,
                Dialog.current_turn == from_turn,
                Dialog.status == "open",
            )
            .values(**values)
            .execution_options(synchronize_session=False)
        )
        return bool(result.rowcount)  # type: ignore[attr-defined]

    def search(
        self,
        robot: str | None = None,
        status: str | None = None,
        limit: int = 100,
        offset: int = 0,
    ) -> list[Dialog]:
        query = select(Dialog).order_by(Dialog.id.desc()).limit(limit).offset(offset)
        if robot is not None:
            query = query.where(Dialog.robot == robot)
        if status is not None:
            query = query.where(Dialog.status == status)
        return list(self.session.scalars(query))

    def last_ended(self, limit: int) -> list[Dialog]:
        # A dialog a reviewer excluded is left out of training altogether (EM and policy).
        query = (
            select(Dialog)
            .where(Dialog.status == "ended", Dialog.excluded.is_(False))
            .order_by(Dialog.id.desc())
            .limit(limit)
        )
        return list(reversed(list(self.session.scalars(query))))


class IdempotencyRepository:
    def __init__(self, session: Session) -> None:
        self.session = session

    def find(self, scope: str, key: str) -> IdempotencyKey | None:
        return self.session.scalar(
            select(IdempotencyKey).where(IdempotencyKey.scope == scope, IdempotencyKey.key == key)
        )

    def add(self, record: IdempotencyKey) -> None:
        self.session.add(record)
        self.session.flush()
