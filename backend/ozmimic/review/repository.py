"""Every query of the research workbench."""

from __future__ import annotations

from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from datetime import datetime
from typing import Any

from sqlalchemy import and_, delete, exists, func, or_, select
from sqlalchemy.orm import Session, defer

from ozmimic.orm import AnnotationEvent, Dialog, DialogNote, DialogTag, Turn

# Columns of a list row: everything but the (large) belief JSON.
_SUMMARY_COLUMNS = (
    Dialog.id,
    Dialog.robot,
    Dialog.mode,
    Dialog.status,
    Dialog.current_turn,
    Dialog.model_version_id,
    Dialog.created_at,
    Dialog.ended_at,
    Dialog.excluded,
    Dialog.meta,
)


@dataclass(frozen=True)
class DialogFilter:
    """The browser's filters; every field is optional and they combine with AND."""

    robot: str | None = None
    mode: str | None = None
    status: str | None = None
    created_from: datetime | None = None
    created_to: datetime | None = None
    model_version_id: int | None = None
    tag: str | None = None
    user_type: str | None = None
    unlabeled: bool | None = None
    excluded: bool | None = None
    dialog_ids: tuple[int, ...] | None = None


def _unlabeled_exists() -> Any:
    # Same predicate as the partial index ix_turns_unlabeled, so the planner can use it.
    return exists().where(Turn.dialog_id == Dialog.id, Turn.label.is_(None), Turn.act.is_not(None))


def _conditions(f: DialogFilter) -> list[Any]:
    conditions: list[Any] = []
    if f.robot is not None:
        conditions.append(Dialog.robot == f.robot)
    if f.mode is not None:
        conditions.append(Dialog.mode == f.mode)
    if f.status is not None:
        conditions.append(Dialog.status == f.status)
    if f.created_from is not None:
        conditions.append(Dialog.created_at >= f.created_from)
    if f.created_to is not None:
        conditions.append(Dialog.created_at < f.created_to)
    if f.model_version_id is not None:
        conditions.append(Dialog.model_version_id == f.model_version_id)
    if f.tag is not None:
        conditions.append(exists().where(DialogTag.dialog_id == Dialog.id, DialogTag.tag == f.tag))
    if f.user_type is not None:
        conditions.append(Dialog.meta["user_type"].as_string() == f.user_type)
    if f.unlabeled is True:
        conditions.append(_unlabeled_exists())
    elif f.unlabeled is False:
        conditions.append(~_unlabeled_exists())
    if f.excluded is not None:
        conditions.append(Dialog.excluded.is_(f.excluded))
    if f.dialog_ids is not None:
        conditions.append(Dialog.id.in_(f.dialog_ids))
    return conditions


class ReviewRepository:
    """Reads and append-only writes of the review area, on one session."""

    def __init__(self, session: Session) -> None:
        self.session = session

    def dialog_imported_as(self, import_digest: str) -> int | None:
        """The dialog stored from the JSONL record with this digest, if any."""
        return self.session.scalar(select(Dialog.id).where(Dialog.import_digest == import_digest))

    def dialogs_recorded_as(self, robot: str, created_at: Any, seed: int) -> list[Dialog]:
        """Dialogs this instance recorded (not imported) with this robot, start and seed:
        the candidates for a record that is this instance's own export."""
        return list(
            self.session.scalars(
                select(Dialog).where(
                    Dialog.robot == robot,
                    Dialog.created_at == created_at,
                    Dialog.seed == seed,
                    Dialog.import_digest.is_(None),
                )
            )
        )

    # ---- browsing ---------------------------------------------------------------------------
    def page(self, f: DialogFilter, before_id: int | None, limit: int) -> list[Any]:
        """One keyset page, newest first: rows with id < `before_id` (no OFFSET scans)."""
        bounds = self.id_bounds(f)
        if bounds is None:
            return []
        query = select(*_SUMMARY_COLUMNS).where(*_conditions(f))
        query = query.where(Dialog.id.between(*bounds))
        if before_id is not None:
            query = query.where(Dialog.id < before_id)
        query = query.order_by(Dialog.id.desc()).limit(limit)
        return list(self.session.execute(query).all())

    def id_bounds(self, f: DialogFilter) -> tuple[int, int] | None:
        """The id range the sparse filters' matches lie in (None: nothing matches).

        Versions, dates, tags and unlabeled turns cluster in time, i.e. in id. Walking the
        primary key backwards (the plan a LIMIT invites) from the newest dialog to an old
        cluster reads every row in between; starting and stopping at the cluster's ends
        costs two index probes per filter.
        """
        ranges: list[Any] = []
        if f.model_version_id is not None:
            ranges.append(
                select(func.min(Dialog.id), func.max(Dialog.id)).where(
                    Dialog.model_version_id == f.model_version_id
                )
            )
        if f.created_from is not None or f.created_to is not None:
            dated = [
                c
                for c in _conditions(
                    DialogFilter(created_from=f.created_from, created_to=f.created_to)
                )
            ]
            # `id + 0`: aggregate over the created_at index, not a primary key walk.
            ranges.append(select(func.min(Dialog.id + 0), func.max(Dialog.id + 0)).where(*dated))
        if f.tag is not None:
            ranges.append(
                select(func.min(DialogTag.dialog_id), func.max(DialogTag.dialog_id)).where(
                    DialogTag.tag == f.tag
                )
            )
        if f.unlabeled is True:
            ranges.append(
                select(func.min(Turn.dialog_id), func.max(Turn.dialog_id)).where(
                    Turn.label.is_(None), Turn.act.is_not(None)
                )
            )
        low, high = 0, 2**31 - 1
        for query in ranges:
            first, last = self.session.execute(query).one()
            if first is None:
                return None
            low, high = max(low, int(first)), min(high, int(last))
        return (low, high) if low <= high else None

    def dialog_ids(self, f: DialogFilter, limit: int | None = None) -> list[int]:
        """Ids matching the filter, oldest first (export and evaluation order)."""
        query = select(Dialog.id).where(*_conditions(f)).order_by(Dialog.id.desc())
        if limit is not None:
            query = query.limit(limit)
        return sorted(self.session.scalars(query))

    def unlabeled_counts(self, dialog_ids: Sequence[int]) -> dict[int, int]:
        if not dialog_ids:
            return {}
        query = (
            select(Turn.dialog_id, func.count())
            .where(Turn.dialog_id.in_(dialog_ids), Turn.label.is_(None), Turn.act.is_not(None))
            .group_by(Turn.dialog_id)
        )
        return {int(d): int(n) for d, n in self.session.execute(query).all()}

    def tags_of(self, dialog_ids: Sequence[int]) -> dict[int, list[str]]:
        result: dict[int, list[str]] = {d: [] for d in dialog_ids}
        if not dialog_ids:
            return result
        query = (
            select(DialogTag.dialog_id, DialogTag.tag)
            .where(DialogTag.dialog_id.in_(dialog_ids))
            .order_by(DialogTag.dialog_id, DialogTag.tag)
        )
        for dialog_id, tag in self.session.execute(query).all():
            result[int(dialog_id)].append(str(tag))
        return result

    # ---- one dialog ------------------------------------------------------------------------
    def dialog(self, dialog_id: int, *, lock: bool = False) -> Dialog | None:
        # The filter state is only needed by the turn loop; it loads on access if ever used.
        query = select(Dialog).where(Dialog.id == dialog_id).options(defer(Dialog.belief))
        if lock:
            query = query.with_for_update()
        return self.session.scalar(query)

    def dialog_with_tags(self, dialog_id: int) -> tuple[Dialog, list[str]] | None:
        """The dialog and its tags in one round trip (the replay's first query)."""
        tags = (
            select(func.aggregate_strings(DialogTag.tag, "\n"))
            .where(DialogTag.dialog_id == Dialog.id)
            .scalar_subquery()
        )
        query = select(Dialog, tags).where(Dialog.id == dialog_id).options(defer(Dialog.belief))
        row = self.session.execute(query).first()
        if row is None:
            return None
        return row[0], sorted(row[1].split("\n")) if row[1] else []

    def turns_with_changes(self, dialog_id: int) -> list[tuple[Turn, int]]:
        """The replay's turns (without φ and filter state) and their annotation counts."""
        changes = (
            select(func.count())
            .where(AnnotationEvent.dialog_id == Turn.dialog_id, AnnotationEvent.turn == Turn.turn)
            .scalar_subquery()
        )
        query = (
            select(Turn, changes)
            .where(Turn.dialog_id == dialog_id)
            .order_by(Turn.turn)
            .options(defer(Turn.features), defer(Turn.belief_state))
        )
        return [(turn, int(count)) for turn, count in self.session.execute(query).all()]

    def dialogs(self, dialog_ids: Sequence[int]) -> list[Dialog]:
        if not dialog_ids:
            return []
        query = select(Dialog).where(Dialog.id.in_(dialog_ids)).order_by(Dialog.id)
        return list(self.session.scalars(query))

    def turns(self, dialog_id: int) -> list[Turn]:
        """A dialog's turns for replay: without φ and the filter state (the bulk of a row)."""
        query = (
            select(Turn)
            .where(Turn.dialog_id == dialog_id)
            .order_by(Turn.turn)
            .options(defer(Turn.features), defer(Turn.belief_state))
        )
        return list(self.session.scalars(query))

    def turns_of(self, dialog_ids: Sequence[int]) -> list[Turn]:
        if not dialog_ids:
            return []
        query = (
            select(Turn).where(Turn.dialog_id.in_(dialog_ids)).order_by(Turn.dialog_id, Turn.turn)
        )
        return list(self.session.scalars(query))

    def turn(self, dialog_id: int, number: int) -> Turn | None:
        return self.session.scalar(
            select(Turn).where(Turn.dialog_id == dialog_id, Turn.turn == number)
        )

    def notes(self, dialog_ids: Sequence[int]) -> list[DialogNote]:
        if not dialog_ids:
            return []
        query = (
            select(DialogNote)
            .where(DialogNote.dialog_id.in_(dialog_ids))
            .order_by(DialogNote.dialog_id, DialogNote.id)
        )
        return list(self.session.scalars(query))

    def tag_rows(self, dialog_ids: Sequence[int]) -> list[DialogTag]:
        if not dialog_ids:
            return []
        query = (
            select(DialogTag)
            .where(DialogTag.dialog_id.in_(dialog_ids))
            .order_by(DialogTag.dialog_id, DialogTag.tag)
        )
        return list(self.session.scalars(query))

    def events(self, dialog_ids: Sequence[int], turn: int | None = None) -> list[AnnotationEvent]:
        if not dialog_ids:
            return []
        query = select(AnnotationEvent).where(AnnotationEvent.dialog_id.in_(dialog_ids))
        if turn is not None:
            query = query.where(AnnotationEvent.turn == turn)
        query = query.order_by(AnnotationEvent.dialog_id, AnnotationEvent.id)
        return list(self.session.scalars(query))

    # ---- append-only writes ----------------------------------------------------------------
    def add(self, row: Any) -> Any:
        self.session.add(row)
        self.session.flush()
        return row

    def add_all(self, rows: Sequence[Any]) -> None:
        self.session.add_all(rows)
        self.session.flush()

    def tag(self, dialog_id: int, tag: str) -> DialogTag | None:
        return self.session.scalar(
            select(DialogTag).where(DialogTag.dialog_id == dialog_id, DialogTag.tag == tag)
        )

    def remove_tag(self, dialog_id: int, tag: str) -> None:
        self.session.execute(
            delete(DialogTag).where(DialogTag.dialog_id == dialog_id, DialogTag.tag == tag)
        )

    def all_tags(self) -> list[tuple[str, int]]:
        query = select(DialogTag.tag, func.count()).group_by(DialogTag.tag).order_by(DialogTag.tag)
        return [(str(t), int(n)) for t, n in self.session.execute(query).all()]

    # ---- reviewers and agreement -------------------------------------------------------------
    def label_events_involving(self, reviewers: Sequence[str]) -> list[AnnotationEvent]:
        """Label events by any of `reviewers`, or that replaced one of their labels."""
        query = (
            select(AnnotationEvent)
            .where(
                AnnotationEvent.field == "label",
                or_(AnnotationEvent.actor.in_(reviewers), AnnotationEvent.old_by.in_(reviewers)),
            )
            .order_by(AnnotationEvent.id)
        )
        return list(self.session.scalars(query))

    def reviewers(self) -> list[tuple[str, int]]:
        query = (
            select(AnnotationEvent.actor, func.count())
            .where(AnnotationEvent.field == "label")
            .group_by(AnnotationEvent.actor)
            .order_by(AnnotationEvent.actor)
        )
        return [(str(a), int(n)) for a, n in self.session.execute(query).all()]

    # ---- dashboard ----------------------------------------------------------------------------
    def intervention_counts(self, last: int) -> list[tuple[int, datetime, int, int]]:
        """Per ended dialog (oldest first, the last `last`): (id, created, suggested, overridden).

        An override is a turn with a suggestion whose teacher label differs from it.
        """
        recent = (
            select(Dialog.id, Dialog.created_at)
            .where(Dialog.status == "ended")
            .order_by(Dialog.id.desc())
            .limit(last)
            .subquery()
        )
        suggested_act = Turn.suggestion["action"].as_string()
        has_suggestion = and_(Turn.suggestion.is_not(None), suggested_act.is_not(None))
        overridden = and_(has_suggestion, Turn.label.is_not(None), Turn.label != suggested_act)
        query = (
            select(
                recent.c.id,
                recent.c.created_at,
                func.count().filter(has_suggestion),
                func.count().filter(overridden),
            )
            .join(Turn, Turn.dialog_id == recent.c.id)
            .group_by(recent.c.id, recent.c.created_at)
            .order_by(recent.c.id)
        )
        return [
            (int(i), created, int(s or 0), int(o or 0))
            for i, created, s, o in self.session.execute(query).all()
        ]

    def stream_dialogs(self, dialog_ids: Sequence[int], chunk: int = 200) -> Iterator[Dialog]:
        for start in range(0, len(dialog_ids), chunk):
            yield from self.dialogs(dialog_ids[start : start + chunk])
