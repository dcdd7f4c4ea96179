"""Every query of the dialog area."""

from __future__ import annotations

import functools
from typing import Any, cast

from sqlalchemy import Connection, Table, and_, bindparam, insert, null, select, update
from sqlalchemy.orm import Session
from sqlalchemy.orm.attributes import set_committed_value

from ozmimic.db.base import utcnow
from ozmimic.models import Dialog, IdempotencyKey, Turn

# Built once: every turn runs these, and building a statement costs more than running it.
_DIALOG = select(Dialog).where(Dialog.id == bindparam("dialog_id"))
# PostgreSQL: serialise writers of one dialog. SQLite: BEGIN IMMEDIATE already did.
_DIALOG_FOR_UPDATE = _DIALOG.with_for_update()
_TURN = select(Turn).where(Turn.dialog_id == bindparam("dialog_id"), Turn.turn == bindparam("turn"))
# The dialog and its current turn in one round trip (the turn loop needs both every time).
_DIALOG_AND_CURRENT = (
    select(Dialog, Turn)
    .outerjoin(Turn, and_(Turn.dialog_id == Dialog.id, Turn.turn == Dialog.current_turn))
    .where(Dialog.id == bindparam("dialog_id"))
)
_DIALOG_AND_CURRENT_FOR_UPDATE = _DIALOG_AND_CURRENT.with_for_update(of=Dialog)
_IDEMPOTENCY_KEY = select(IdempotencyKey).where(
    IdempotencyKey.scope == bindparam("scope"), IdempotencyKey.key == bindparam("key")
)


_DIALOGS = cast(Table, Dialog.__table__)


@functools.cache
def _advance_statement(names: frozenset[str]) -> Any:
    # A Core UPDATE built once per set of columns: building it (or taking the ORM-enabled
    # path) costs several times what SQLite needs to run it.
    return (
        update(_DIALOGS)
        .where(
            _DIALOGS.c.id == bindparam("dialog_id"),
            _DIALOGS.c.current_turn == bindparam("from_turn"),
            _DIALOGS.c.status == "open",
        )
        .values({name: bindparam(f"new_{name}") for name in sorted(names)})
    )


_TURNS = cast(Table, Turn.__table__)
_INSERT_TURN = insert(_TURNS)
_TURN_COLUMNS = tuple(column.key for column in _TURNS.columns if column.key != "id")


@functools.cache
def _turn_update_statement(names: frozenset[str], nulls: frozenset[str]) -> Any:
    # SQL NULL for None, as the ORM would write: a bound None is JSON 'null' in a JSON column.
    return (
        update(_TURNS)
        .where(_TURNS.c.id == bindparam("turn_id"))
        .values(
            {name: null() if name in nulls else bindparam(f"new_{name}") for name in sorted(names)}
        )
    )


_KEYS = cast(Table, IdempotencyKey.__table__)
_INSERT_KEY = insert(_KEYS)
_KEY_COLUMNS = ("scope", "key", "method", "path", "request_hash", "status_code", "response")


def _core_connection(session: Session) -> Connection:
    # Core statements straight on the transaction's connection: through Session.execute
    # each one would also pay for the ORM's execution machinery, which it does not use.
    return session.connection()


class DialogRepository:
    def __init__(self, session: Session) -> None:
        self.session = session

    def _core(self) -> Connection:
        return _core_connection(self.session)

    def get(self, dialog_id: int, *, lock: bool = False) -> Dialog | None:
        query = _DIALOG_FOR_UPDATE if lock else _DIALOG
        return self.session.scalar(query, {"dialog_id": dialog_id})

    def get_with_current_turn(
        self, dialog_id: int, *, lock: bool = False
    ) -> tuple[Dialog, Turn | None] | None:
        query = _DIALOG_AND_CURRENT_FOR_UPDATE if lock else _DIALOG_AND_CURRENT
        row = self.session.execute(query, {"dialog_id": dialog_id}).first()
        return None if row is None else (row[0], row[1])

    def add(self, dialog: Dialog) -> Dialog:
        self.session.add(dialog)
        self.session.flush()
        return dialog

    def add_turn(self, turn: Turn) -> Turn:
        """Insert a new turn with a prebuilt Core INSERT; the object stays out of the session.

        The turn loop writes every row itself: the ORM's flush of one row costs several
        times what SQLite needs to store it.
        """
        # Unset columns are left out, so they are SQL NULL: a None bound to a JSON column
        # would be stored as the JSON text 'null', which IS NOT NULL in queries.
        values = {
            name: value for name in _TURN_COLUMNS if (value := getattr(turn, name)) is not None
        }
        result = self._core().execute(_INSERT_TURN, values)
        inserted = result.inserted_primary_key
        assert inserted is not None
        set_committed_value(turn, "id", inserted[0])
        return turn

    def update_turn(self, turn: Turn, **values: Any) -> None:
        """Write ``values`` to the turn's row and mirror them on ``turn`` (left clean)."""
        nulls = frozenset(name for name, value in values.items() if value is None)
        statement = _turn_update_statement(frozenset(values), nulls)
        params = {f"new_{name}": value for name, value in values.items() if value is not None}
        self._core().execute(statement, {"turn_id": turn.id, **params})
        for name, value in values.items():
            set_committed_value(turn, name, value)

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
        statement = _advance_statement(frozenset(values))
        params = {f"new_{name}": value for name, value in values.items()}
        result = self._core().execute(
            statement, {"dialog_id": dialog_id, "from_turn": from_turn, **params}
        )
        return bool(result.rowcount)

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
        # A prebuilt Core INSERT: the ORM's flush of one row costs several times more.
        values = {name: getattr(record, name) for name in _KEY_COLUMNS}
        values["created_at"] = record.created_at or utcnow()
        _core_connection(self.session).execute(_INSERT_KEY, values)
