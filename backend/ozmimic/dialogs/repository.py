"""Every query of the dialog area."""

from __future__ import annotations

import functools
from dataclasses import dataclass, fields
from datetime import datetime
from typing import Any, cast

from sqlalchemy import (
    Connection,
    Table,
    and_,
    bindparam,
    func,
    insert,
    null,
    or_,
    select,
    update,
)
from sqlalchemy.orm import Session, aliased, defer

from ozmimic.db.base import aware, utcnow
from ozmimic.dialogs.engine import DialogState, TurnState
from ozmimic.orm import Dialog, IdempotencyKey, Turn

# Built once: every turn runs these, and building a statement costs more than running it.
_TURN = select(Turn).where(Turn.dialog_id == bindparam("dialog_id"), Turn.turn == bindparam("turn"))
_IDEMPOTENCY_KEY = select(IdempotencyKey).where(
    IdempotencyKey.scope == bindparam("scope"), IdempotencyKey.key == bindparam("key")
)


_DIALOGS = cast(Table, Dialog.__table__)
_TURNS = cast(Table, Turn.__table__)
_KEYS = cast(Table, IdempotencyKey.__table__)


@dataclass(frozen=True, slots=True)
class StoredAnswer:
    """What an earlier request with the same Idempotency-Key was answered."""

    request_hash: str
    status_code: int
    response: dict[str, Any]


@dataclass(frozen=True, slots=True)
class TurnLoopState:
    """What the turn loop loads: the dialog, its current turn, the answer stored for the
    request's idempotency key."""

    dialog: DialogState
    turn: TurnState | None
    answer: StoredAnswer | None


_LOOP_DIALOG_COLUMNS = [f.name for f in fields(DialogState) if f.name != "belief"]
_LOOP_TURN_COLUMNS = [f.name for f in fields(TurnState) if f.name != "suggestion"]
_ANSWER_COLUMNS = [f.name for f in fields(StoredAnswer)]


def _loop_select(belief: bool, answer: bool, suggestion: bool) -> Any:
    """The columns `_loop_state` reads: dialogs joined to their current turn (and the
    stored answer for an idempotency key), for any ``WHERE``."""
    columns: list[Any] = [_DIALOGS.c[name] for name in _LOOP_DIALOG_COLUMNS]
    columns += [_TURNS.c[name].label(f"turn_{name}") for name in _LOOP_TURN_COLUMNS]
    joined = _DIALOGS.outerjoin(
        _TURNS, and_(_TURNS.c.dialog_id == _DIALOGS.c.id, _TURNS.c.turn == _DIALOGS.c.current_turn)
    )
    if answer:
        columns += [_KEYS.c[name].label(f"key_{name}") for name in _ANSWER_COLUMNS]
        joined = joined.outerjoin(
            _KEYS, and_(_KEYS.c.scope == bindparam("scope"), _KEYS.c.key == bindparam("key"))
        )
    if belief:
        columns.append(_DIALOGS.c.belief)
    if suggestion:
        columns.append(_TURNS.c.suggestion)
    return select(*columns).select_from(joined)


@functools.cache
def _loop_state_statement(belief: bool, answer: bool, suggestion: bool = False) -> Any:
    """The dialog, its current turn and (optionally) the stored answer for the request's
    idempotency key, in one Core query: the turn loop needs all three every time."""
    return _loop_select(belief, answer, suggestion).where(_DIALOGS.c.id == bindparam("dialog_id"))


# PostgreSQL: serialise writers of one dialog (SQLite: BEGIN IMMEDIATE already did). A
# statement of its own, before the read: a read that waited for the lock sees only the
# locked row as it is now, and the other tables as they were when it started, so it would
# miss the idempotency record that the request it waited for has just committed.
_LOCK_DIALOG = (
    select(_DIALOGS.c.id).where(_DIALOGS.c.id == bindparam("dialog_id")).with_for_update()
)


def _loop_state(row: Any, belief: bool, answer: bool, suggestion: bool = False) -> TurnLoopState:
    n_dialog, n_turn = len(_LOOP_DIALOG_COLUMNS), len(_LOOP_TURN_COLUMNS)
    extra = list(row[n_dialog + n_turn + (len(_ANSWER_COLUMNS) if answer else 0) :])
    suggested = extra.pop() if suggestion else None
    dialog = DialogState(*row[:n_dialog], *(extra[:1] if belief else []))
    values = dict(zip(_LOOP_TURN_COLUMNS, row[n_dialog : n_dialog + n_turn], strict=True))
    turn = None
    if values["id"] is not None:
        values["opened_at"] = aware(values["opened_at"])
        if values["proposal_deadline"] is not None:
            values["proposal_deadline"] = aware(values["proposal_deadline"])
        values["held"] = bool(values["held"])
        turn = TurnState(**values, suggestion=suggested)
    stored = None
    if answer:
        answer_values = row[n_dialog + n_turn : n_dialog + n_turn + len(_ANSWER_COLUMNS)]
        if answer_values[0] is not None:
            stored = StoredAnswer(*answer_values)
    return TurnLoopState(dialog, turn, stored)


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


_INSERT_TURN = insert(_TURNS)
_INSERT_DIALOG = insert(_DIALOGS)
# The ORM attribute `meta` is the column "metadata" (a name SQLAlchemy reserves).
_DIALOG_COLUMN_OF = {attr.key: attr.columns[0].key for attr in Dialog.__mapper__.column_attrs}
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


_INSERT_KEY = insert(_KEYS)

# supervised: the current turn of an open supervised dialog whose proposal's clock runs.
_RUNNING_CLOCK = and_(
    _TURNS.c.act.is_(None),
    _TURNS.c.held.is_(False),
    _TURNS.c.proposal_deadline.is_not(None),
    _DIALOGS.c.id == _TURNS.c.dialog_id,
    _DIALOGS.c.current_turn == _TURNS.c.turn,
    _DIALOGS.c.status == "open",
    _DIALOGS.c.mode == "supervised",
)
_NEXT_DEADLINE = select(func.min(_TURNS.c.proposal_deadline)).where(_RUNNING_CLOCK)
_DUE_DIALOGS = (
    select(_TURNS.c.dialog_id)
    .where(_RUNNING_CLOCK, _TURNS.c.proposal_deadline <= bindparam("now"))
    .order_by(_TURNS.c.proposal_deadline)
    .limit(bindparam("limit"))
)

_ANSWERED_TURNS = select(Turn).options(
    defer(Turn.features, raiseload=True), defer(Turn.belief_state, raiseload=True)
)

# Every due proposal's dialog and turn (and the version that suggested it) in one read: a
# cluster of deadlines (robots that started together) is committed in one transaction, and
# a read per proposal made the last of a cluster wait for all the reads before it.
_DUE_STATE = (
    _loop_select(belief=False, answer=False, suggestion=True)
    .add_columns(_TURNS.c.model_version_id)
    .where(_DIALOGS.c.id.in_(bindparam("ids", expanding=True)))
    .order_by(_TURNS.c.proposal_deadline)
)
_LOCK_DIALOGS = (
    select(_DIALOGS.c.id)
    .where(_DIALOGS.c.id.in_(bindparam("ids", expanding=True)))
    .order_by(_DIALOGS.c.id)  # one order for every replica: no deadlock between them
    .with_for_update()
)

# The robot was heard from: a poll's touch (an observation writes it with its advance).
_TOUCH_ACTIVITY = (
    update(_DIALOGS)
    .where(_DIALOGS.c.id == bindparam("dialog_id"), _DIALOGS.c.status == "open")
    .values(last_activity_at=bindparam("activity_at"), stale_at=null())
)
# Compare-and-set: only one process (and one scan) announces a dialog as stale.
_MARK_STALE = (
    update(_DIALOGS)
    .where(_DIALOGS.c.id == bindparam("dialog_id"), _DIALOGS.c.stale_at.is_(None))
    .values(stale_at=bindparam("marked_at"))
)


# What an answer about a dialog shows (attribute names), with what `DialogState` reads:
# read as plain values, so a dialog has one shape outside this module. (Timestamps come
# back aware on SQLite too: `db.engine.UtcSqliteDateTime`.)
_DIALOG_ANSWER_COLUMNS = (
    "id",
    "robot",
    "mode",
    "beta",
    "exhibit",
    "meta",
    "status",
    "current_turn",
    "seed",
    "marginals",
    "model_version_id",
    "created_by",
    "created_at",
    "ended_at",
    "end_reason",
    "last_activity_at",
)
_ANSWER = select(*(getattr(Dialog, name) for name in _DIALOG_ANSWER_COLUMNS))
_ANSWER_OF = _ANSWER.where(Dialog.id == bindparam("dialog_id"))


def _answer_values(row: Any) -> dict[str, Any]:
    return dict(zip(_DIALOG_ANSWER_COLUMNS, row, strict=True))


def state_of(values: dict[str, Any]) -> DialogState:
    """The turn loop's view of a dialog read as answer values."""
    return DialogState(*(values[name] for name in _LOOP_DIALOG_COLUMNS))


@dataclass(frozen=True, slots=True)
class DueProposal:
    """A supervised dialog whose current turn's proposal is due, as the turn loop reads it."""

    dialog: DialogState
    turn: TurnState
    model_version_id: int | None


@dataclass(frozen=True, slots=True)
class StaleDialog:
    id: int
    robot: str
    current_turn: int
    last_activity_at: datetime


@dataclass(frozen=True, slots=True)
class UnlabeledRow:
    """A policy turn without a label, its dialog's robot and status, and b_{turn-1}."""

    turn: Turn
    robot: str
    dialog_status: str
    previous_marginals: dict[str, Any] | None


_CORE_CONNECTION = "ozmimic_core_connection"


def _core_connection(session: Session) -> Connection:
    # Core statements straight on the transaction's connection: through Session.execute
    # each one would also pay for the ORM's execution machinery, which it does not use.
    # Kept for the transaction: Session.connection() walks the session's transaction
    # machinery on every call, which cost an observation's writer as much as one statement.
    transaction = session.get_transaction()
    cached: tuple[object, Connection] | None = session.info.get(_CORE_CONNECTION)
    if cached is not None and transaction is not None and cached[0] is transaction:
        return cached[1]
    connection = session.connection()
    session.info[_CORE_CONNECTION] = (session.get_transaction(), connection)
    return connection


class DialogRepository:
    def __init__(self, session: Session) -> None:
        self.session = session

    def _core(self) -> Connection:
        return _core_connection(self.session)

    def answer_values(self, dialog_id: int) -> dict[str, Any] | None:
        """The stored dialog as answers show it (`_DIALOG_ANSWER_COLUMNS`)."""
        row = self.session.execute(_ANSWER_OF, {"dialog_id": dialog_id}).first()
        return None if row is None else _answer_values(row)

    def update_dialog(self, dialog_id: int, values: dict[str, Any]) -> None:
        """Write ``values`` (attribute names) to the dialog's row."""
        columns = {_DIALOG_COLUMN_OF[name]: value for name, value in values.items()}
        self._core().execute(update(_DIALOGS).where(_DIALOGS.c.id == dialog_id).values(columns))

    def turn_loop_state(
        self,
        dialog_id: int,
        *,
        lock: bool = False,
        belief: bool = False,
        idempotency: tuple[str, str] | None = None,
        suggestion: bool = False,
    ) -> TurnLoopState | None:
        """The dialog and its current turn; ``idempotency`` (scope, key) also reads the
        answer stored for that key, ``belief`` the dialog's belief state, ``suggestion``
        the turn's suggestion."""
        connection = self._core()
        params: dict[str, Any] = {"dialog_id": dialog_id}
        locking = lock and connection.dialect.name != "sqlite"
        if locking and connection.execute(_LOCK_DIALOG, params).first() is None:
            return None
        if idempotency is not None:
            params["scope"], params["key"] = idempotency
        answer = idempotency is not None
        statement = _loop_state_statement(belief, answer, suggestion)
        row = connection.execute(statement, params).first()
        return None if row is None else _loop_state(row, belief, answer, suggestion)

    def insert(self, row: dict[str, Any]) -> int:
        """Insert a dialog (attribute values) with a prebuilt Core INSERT; returns its id."""
        values = {_DIALOG_COLUMN_OF[name]: value for name, value in row.items()}
        inserted = self._core().execute(_INSERT_DIALOG, values).inserted_primary_key
        assert inserted is not None
        return int(inserted[0])

    def add_turn(self, row: dict[str, Any]) -> int:
        """Insert a turn (column values) with a prebuilt Core INSERT; returns its id.

        The turn loop writes every row itself: the ORM's flush of one row costs several
        times what SQLite needs to store it.
        """
        # None values are left out, so they are SQL NULL: a None bound to a JSON column
        # would be stored as the JSON text 'null', which IS NOT NULL in queries.
        values = {name: value for name, value in row.items() if value is not None}
        inserted = self._core().execute(_INSERT_TURN, values).inserted_primary_key
        assert inserted is not None
        return int(inserted[0])

    def update_turn(self, turn_id: int, values: dict[str, Any]) -> None:
        """Write ``values`` (column values; None is SQL NULL) to the turn's row."""
        nulls = frozenset(name for name, value in values.items() if value is None)
        statement = _turn_update_statement(frozenset(values), nulls)
        params = {f"new_{name}": value for name, value in values.items() if value is not None}
        self._core().execute(statement, {"turn_id": turn_id, **params})

    def commit_proposal(self, turn_id: int, values: dict[str, Any], now: datetime) -> bool:
        """Compare-and-set: write ``values`` only if the turn is still undecided, not held,
        and its deadline has come (so one replica, once, commits a proposal)."""
        statement = (
            update(_TURNS)
            .where(
                _TURNS.c.id == turn_id,
                _TURNS.c.act.is_(None),
                _TURNS.c.held.is_(False),
                _TURNS.c.proposal_deadline <= now,
            )
            .values({name: null() if value is None else value for name, value in values.items()})
        )
        return bool(self._core().execute(statement).rowcount)

    def next_deadline(self) -> datetime | None:
        """The earliest deadline of a proposal whose clock runs."""
        value = self._core().execute(_NEXT_DEADLINE).scalar()
        return None if value is None else aware(value)

    def due_dialogs(self, now: datetime, limit: int = 100) -> list[int]:
        """Dialogs whose current proposal is due at ``now``, the earliest first."""
        rows = self._core().execute(_DUE_DIALOGS, {"now": now, "limit": limit})
        return [int(row[0]) for row in rows]

    def due_proposals(self, now: datetime, limit: int = 100) -> list[DueProposal]:
        """The dialogs whose current proposal is due at ``now`` (their rows locked on
        PostgreSQL), earliest deadline first; ``DialogState``/``TurnState`` as loaded now."""
        connection = self._core()
        ids = self.due_dialogs(now, limit)
        if not ids:
            return []
        if connection.dialect.name != "sqlite":
            connection.execute(_LOCK_DIALOGS, {"ids": ids}).all()
        due = []
        for row in connection.execute(_DUE_STATE, {"ids": ids}):
            state = _loop_state(row[:-1], belief=False, answer=False, suggestion=True)
            assert state.turn is not None  # due: its current turn has a running clock
            due.append(DueProposal(state.dialog, state.turn, row[-1]))
        return due

    def turn(self, dialog_id: int, turn: int) -> Turn | None:
        return self.session.scalar(_TURN, {"dialog_id": dialog_id, "turn": turn})

    def turns(self, dialog_id: int) -> list[Turn]:
        """The dialog's turns as answers show them. The feature vector and the full belief
        state are not read (no answer shows them; decoding their JSON was a third of a
        dialog's detail)."""
        query = _ANSWERED_TURNS.where(Turn.dialog_id == dialog_id).order_by(Turn.turn)
        return list(self.session.scalars(query))

    def turns_of(self, dialog_ids: list[int]) -> list[Turn]:
        if not dialog_ids:
            return []
        query = (
            select(Turn).where(Turn.dialog_id.in_(dialog_ids)).order_by(Turn.dialog_id, Turn.turn)
        )
        return list(self.session.scalars(query))

    def advance(self, dialog_id: int, from_turn: int, values: dict[str, Any]) -> bool:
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
    ) -> list[dict[str, Any]]:
        """Dialogs as answers show them, newest first."""
        query = _ANSWER.order_by(Dialog.id.desc()).limit(limit).offset(offset)
        if robot is not None:
            query = query.where(Dialog.robot == robot)
        if status is not None:
            query = query.where(Dialog.status == status)
        return [_answer_values(row) for row in self.session.execute(query)]

    # ---- lifecycle: activity, stale dialogs, the label queue ---------------------------------
    def touch_activity(self, dialog_id: int, at: datetime) -> None:
        """The robot was heard from ``at`` (an open dialog only): it is not stale."""
        self._core().execute(_TOUCH_ACTIVITY, {"dialog_id": dialog_id, "activity_at": at})

    def mark_stale(
        self, silent_since: datetime, at: datetime, limit: int = 100
    ) -> list[StaleDialog]:
        """Open dialogs silent since before ``silent_since`` and not announced yet, marked
        ``stale_at = at`` (each by exactly one caller)."""
        heard = func.coalesce(_DIALOGS.c.last_activity_at, _DIALOGS.c.created_at)
        query = (
            select(_DIALOGS.c.id, _DIALOGS.c.robot, _DIALOGS.c.current_turn, heard)
            .where(
                _DIALOGS.c.status == "open",
                _DIALOGS.c.stale_at.is_(None),
                heard < silent_since,
            )
            .order_by(_DIALOGS.c.id)
            .limit(limit)
        )
        connection = self._core()
        marked = []
        for dialog_id, robot, turn, last in connection.execute(query).all():
            result = connection.execute(_MARK_STALE, {"dialog_id": dialog_id, "marked_at": at})
            if result.rowcount:
                marked.append(StaleDialog(dialog_id, robot, turn, aware(last)))
        return marked

    def unlabeled_policy_turns(
        self, dialog_id: int | None, ended_since: datetime, limit: int
    ) -> list[UnlabeledRow]:
        """Turns the policy decided that carry no label (nor an exclusion), of open dialogs
        and of dialogs ended since ``ended_since``, oldest first."""
        previous = aliased(Turn)
        query = (
            select(Turn, Dialog.robot, Dialog.status, previous.marginals)
            .join(Dialog, Dialog.id == Turn.dialog_id)
            .outerjoin(
                previous,
                and_(previous.dialog_id == Turn.dialog_id, previous.turn == Turn.turn - 1),
            )
            .where(
                Turn.source == "policy",
                Turn.act.is_not(None),
                Turn.label.is_(None),
                Turn.excluded.is_(False),
                Dialog.excluded.is_(False),
                or_(Dialog.status == "open", Dialog.ended_at >= ended_since),
            )
            .order_by(Turn.dialog_id, Turn.turn)
            .limit(limit)
        )
        if dialog_id is not None:
            query = query.where(Turn.dialog_id == dialog_id)
        return [UnlabeledRow(*row) for row in self.session.execute(query).all()]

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

    def find(self, scope: str, key: str) -> StoredAnswer | None:
        record = self.session.scalar(_IDEMPOTENCY_KEY, {"scope": scope, "key": key})
        if record is None:
            return None
        return StoredAnswer(record.request_hash, record.status_code, record.response)

    def add(
        self,
        *,
        scope: str,
        key: str,
        method: str,
        path: str,
        request_hash: str,
        status_code: int,
        response: dict[str, Any],
    ) -> None:
        # A prebuilt Core INSERT: the ORM's flush of one row costs several times more.
        values = {
            "scope": scope,
            "key": key,
            "method": method,
            "path": path,
            "request_hash": request_hash,
            "status_code": status_code,
            "response": response,
            "created_at": utcnow(),
        }
        _core_connection(self.session).execute(_INSERT_KEY, values)
