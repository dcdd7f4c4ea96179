"""Every query of the dialog area."""

from __future__ import annotations

from typing import Any

from sqlalchemy import bindparam, select, update
from sqlalchemy.orm import Session

from ozmimic.models import Dialog, IdempotencyKey, Turn

# Built once: every turn runs these, and building a statement costs more than running it.
_DIALOG = select(Dialog).where(Dialog.id == bindparam("dialog_id"))
# PostgreSQL: serialise writers of one dialog. SQLite: BEGIN IMMEDIATE already did.
_DIALOG_FOR_UPDATE = _DIALOG.with_for_update()
_TURN = select(Turn).where(Turn.dialog_id == bindparam("dialog_id"), Turn.turn == bindparam("turn"))
_IDEMPOTENCY_KEY = select(IdempotencyKey).where(
    IdempotencyKey.scope == bindparam("scope"), IdempotencyKey.key == bindparam("key")
)


class DialogRepository:
    def __init__(self, session: Session) -> None:
        self.session = session

    def get(self, dialog_id: int, *, lock: bool = False) -> Dialog | None:
        query = _DIALOG_FOR_UPDATE if lock else _DIALOG
        return self.session.scalar(query, {"dialog_id": dialog_id})

    def add(self, dialog: Dialog) -> Dialog:
        self.session.add(dialog)
        self.session.flush()
        return dialog

    def add_turn(self, turn: Turn) -> Turn:
        self.session.add(turn)
        self.session.flush()
        return turn

    def turn(self, dialog_id: int, turn: int) -> Turn | None:
        return self.session.scalar(_TURN, {"dialog_id": dialog_id, "turn": turn})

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
        return self.session.scalar(_IDEMPOTENCY_KEY, {"scope": scope, "key": key})

    def add(self, record: IdempotencyKey) -> None:
        # Written by the commit's flush: it is always the request's last change.
        self.session.add(record)
