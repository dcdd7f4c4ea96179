"""Browsing, replay and annotation of recorded dialogs; reviewer agreement.

Every change a reviewer makes is appended to `annotation_events` with the value it
replaces (and who gave that value, when), then applied to the turn or dialog; nothing is
overwritten without a trace. Services only flush: the request's session commits.
"""

from __future__ import annotations

import threading
import weakref
from collections import defaultdict
from typing import Any

from sqlalchemy.orm import Session

from ozmimic.auth.principal import Principal
from ozmimic.auth.repository import AuditRepository
from ozmimic.db.base import utcnow
from ozmimic.db.session import on_commit
from ozmimic.errors import Conflict, InvalidInput, NotFound
from ozmimic.orm import AnnotationEvent, Dialog, DialogNote, DialogTag, Turn
from ozmimic.registry.cache import LoadedModel
from ozmimic.registry.repository import ModelVersionRepository
from ozmimic.review.repository import DialogFilter, ReviewRepository
from ozmimic.review.runtime import ReviewRuntime
from ozmimic.review.schemas import (
    Agreement,
    AnnotationEventOut,
    DialogPage,
    DialogRow,
    ExclusionIn,
    NoteIn,
    NoteOut,
    Replay,
    ReplayTurn,
    ReviewerCount,
    TagCount,
    TurnLabelIn,
)


def model_for(session: Session, runtime: ReviewRuntime, version_id: int | None) -> LoadedModel:
    """The model version a dialog ran with (the active one for imported dialogs)."""
    if version_id is None:
        return runtime.models.get(session)
    # A version the caller named that does not exist is their mistake (404), not an outage.
    if ModelVersionRepository(session).get(version_id) is None:
        raise NotFound(f"no model version {version_id}", field="version")
    return runtime.models.version(session, version_id)


# b_0 of each version, per running app (θ of a version never changes once stored).
_INITIAL_BELIEFS: weakref.WeakKeyDictionary[Any, dict[int, Any]] = weakref.WeakKeyDictionary()
_INITIAL_LOCK = threading.Lock()


def initial_belief(session: Session, runtime: ReviewRuntime, version_id: int | None) -> Any:
    """Marginals of b_0 under a version, cached: building a tracker costs milliseconds."""
    loaded = None
    if version_id is None:
        loaded = runtime.models.get(session)
        version_id = loaded.version_id
    with _INITIAL_LOCK:
        cached = _INITIAL_BELIEFS.setdefault(runtime.models, {}).get(version_id)
    if cached is not None:
        return cached
    loaded = loaded or model_for(session, runtime, version_id)
    marginals = loaded.tracker.posterior(loaded.tracker.initial_state()).marginals
    with _INITIAL_LOCK:
        _INITIAL_BELIEFS[runtime.models][version_id] = marginals
    return marginals


def event_out(event: AnnotationEvent) -> AnnotationEventOut:
    return AnnotationEventOut.model_validate(event, from_attributes=True)


def replay_turn(turn: Turn, changes: int) -> ReplayTurn:
    return ReplayTurn(
        turn=turn.turn,
        act=turn.act,
        summary_act=turn.summary_act,
        speech_act=turn.speech_act,
        source=turn.source,
        decided_by=turn.decided_by,
        mode=turn.mode,
        provenance=turn.provenance,
        decision_latency_ms=turn.decision_latency_ms,
        suggestion=turn.suggestion,
        confidence=turn.confidence,
        teacher_turn=turn.teacher_turn,
        label=turn.label,
        label_by=turn.label_by,
        label_at=turn.label_at,
        label_reason=turn.label_reason,
        excluded=bool(turn.excluded),
        observation=turn.observation,
        belief=turn.marginals,
        model_version_id=turn.model_version_id,
        opened_at=turn.opened_at,
        decided_at=turn.decided_at,
        observed_at=turn.observed_at,
        changes=changes,
    )


def cohen_kappa(pairs: list[tuple[str, str]]) -> tuple[float | None, float | None, list[str], Any]:
    """(kappa, observed agreement, labels, confusion) of label pairs (a, b)."""
    labels = sorted({a for a, _ in pairs} | {b for _, b in pairs})
    index = {label: i for i, label in enumerate(labels)}
    confusion = [[0] * len(labels) for _ in labels]
    for a, b in pairs:
        confusion[index[a]][index[b]] += 1
    n = len(pairs)
    if n == 0:
        return None, None, labels, confusion
    observed = sum(confusion[i][i] for i in range(len(labels))) / n
    row = [sum(r) / n for r in confusion]
    column = [sum(confusion[i][j] for i in range(len(labels))) / n for j in range(len(labels))]
    expected = sum(r * c for r, c in zip(row, column, strict=True))
    if n < 2 or expected >= 1.0:
        # Both reviewers used a single, identical label: chance agreement is total.
        return None, observed, labels, confusion
    return (observed - expected) / (1.0 - expected), observed, labels, confusion


class ReviewService:
    """The workbench's operations for one request: its session, the runtime, the caller."""

    def __init__(self, session: Session, runtime: ReviewRuntime, principal: Principal) -> None:
        self.session = session
        self.runtime = runtime
        self.principal = principal
        self.repo = ReviewRepository(session)

    # ---- browsing -----------------------------------------------------------------------
    def browse(self, f: DialogFilter, cursor: int | None, limit: int) -> DialogPage:
        rows = self.repo.page(f, cursor, limit + 1)
        more = len(rows) > limit
        rows = rows[:limit]
        ids = [int(r.id) for r in rows]
        unlabeled = self.repo.unlabeled_counts(ids)
        tags = self.repo.tags_of(ids)
        items = [
            DialogRow(
                id=r.id,
                robot=r.robot,
                mode=r.mode,
                status=r.status,
                turns=r.current_turn,
                model_version_id=r.model_version_id,
                created_at=r.created_at,
                ended_at=r.ended_at,
                excluded=bool(r.excluded),
                user_type=_user_type(r.meta),
                tags=tags.get(r.id, []),
                unlabeled_turns=unlabeled.get(r.id, 0),
            )
            for r in rows
        ]
        return DialogPage(items=items, next_cursor=ids[-1] if more and ids else None)

    def _dialog(self, dialog_id: int, *, lock: bool = False) -> Dialog:
        dialog = self.repo.dialog(dialog_id, lock=lock)
        if dialog is None:
            raise NotFound(f"no dialog with id {dialog_id}", field="dialog_id")
        return dialog

    def _turn(self, dialog: Dialog, number: int) -> Turn:
        turn = self.repo.turn(dialog.id, number)
        if turn is None:
            raise NotFound(f"dialog {dialog.id} has no turn {number}", field="turn")
        return turn

    def replay(self, dialog_id: int) -> Replay:
        # Three round trips: dialog + tags, turns + change counts, notes.
        found = self.repo.dialog_with_tags(dialog_id)
        if found is None:
            raise NotFound(f"no dialog with id {dialog_id}", field="dialog_id")
        dialog, tags = found
        turns = self.repo.turns_with_changes(dialog.id)
        initial = initial_belief(self.session, self.runtime, dialog.model_version_id)
        notes = [
            NoteOut(id=n.id, turn=n.turn, body=n.body, author=n.author, created_at=n.created_at)
            for n in self.repo.notes([dialog.id])
        ]
        return Replay(
            id=dialog.id,
            robot=dialog.robot,
            mode=dialog.mode,
            beta=dialog.beta,
            exhibit=dialog.exhibit,
            metadata=dialog.meta,
            status=dialog.status,
            model_version_id=dialog.model_version_id,
            created_by=dialog.created_by,
            created_at=dialog.created_at,
            ended_at=dialog.ended_at,
            end_reason=dialog.end_reason,
            excluded=bool(dialog.excluded),
            initial_belief=initial,
            tags=tags,
            notes=notes,
            turns=[replay_turn(turn, changes) for turn, changes in turns],
        )

    def history(self, dialog_id: int, turn: int | None) -> list[AnnotationEventOut]:
        dialog = self._dialog(dialog_id)
        return [event_out(e) for e in self.repo.events([dialog.id], turn)]

    # ---- annotation ---------------------------------------------------------------------
    def _record(self, dialog: Dialog, turn: int | None, field: str, **values: Any) -> None:
        self.repo.add(
            AnnotationEvent(
                dialog_id=dialog.id,
                turn=turn,
                field=field,
                actor=self.principal.label,
                at=utcnow(),
                **values,
            )
        )
        AuditRepository(self.session).record(
            self.principal.label,
            f"review.{field}",
            f"dialog:{dialog.id}" + (f"/turn:{turn}" if turn is not None else ""),
            old=values.get("old_value"),
            new=values.get("new_value"),
        )

    def _announce(self, dialog: Dialog, turn: int, **payload: Any) -> None:
        bus, dialog_id, robot = self.runtime.bus, dialog.id, dialog.robot
        on_commit(self.session, lambda: bus.publish("label", dialog_id, turn, robot, **payload))

    def set_label(self, dialog_id: int, number: int, body: TurnLabelIn) -> ReplayTurn:
        domain = self.runtime.domain
        if body.label is not None and body.label not in domain.system_act_names:
            known = ", ".join(domain.system_act_names)
            raise InvalidInput(f"label: unknown act {body.label!r}; known: {known}", field="label")
        dialog = self._dialog(dialog_id, lock=True)
        turn = self._turn(dialog, number)
        now = utcnow()
        self._record(
            dialog,
            number,
            "label",
            old_value=turn.label,
            new_value=body.label,
            old_by=turn.label_by,
            old_at=turn.label_at,
            reason=body.reason,
        )
        turn.label, turn.label_by, turn.label_at = body.label, self.principal.label, now
        turn.label_reason = body.reason
        self.session.flush()
        self._announce(dialog, number, label=body.label)
        return self._turn_out(dialog, turn)

    def set_turn_exclusion(self, dialog_id: int, number: int, body: ExclusionIn) -> ReplayTurn:
        dialog = self._dialog(dialog_id, lock=True)
        turn = self._turn(dialog, number)
        self._record(
            dialog,
            number,
            "excluded",
            old_value=bool(turn.excluded),
            new_value=body.excluded,
            reason=body.reason,
        )
        turn.excluded = body.excluded
        self.session.flush()
        self._announce(dialog, number, label=turn.label, excluded=body.excluded)
        return self._turn_out(dialog, turn)

    def _turn_out(self, dialog: Dialog, turn: Turn) -> ReplayTurn:
        changes = len(self.repo.events([dialog.id], turn.turn))
        return replay_turn(turn, changes)

    def set_dialog_exclusion(self, dialog_id: int, body: ExclusionIn) -> Replay:
        dialog = self._dialog(dialog_id, lock=True)
        self._record(
            dialog,
            None,
            "dialog_excluded",
            old_value=bool(dialog.excluded),
            new_value=body.excluded,
            reason=body.reason,
        )
        dialog.excluded = body.excluded
        self.session.flush()
        return self.replay(dialog_id)

    def add_tag(self, dialog_id: int, tag: str) -> list[str]:
        dialog = self._dialog(dialog_id, lock=True)
        if self.repo.tag(dialog.id, tag) is None:
            self.repo.add(DialogTag(dialog_id=dialog.id, tag=tag, created_by=self.principal.label))
            self._record(dialog, None, "tag_added", new_value=tag)
        return self.repo.tags_of([dialog.id])[dialog.id]

    def remove_tag(self, dialog_id: int, tag: str) -> list[str]:
        dialog = self._dialog(dialog_id, lock=True)
        existing = self.repo.tag(dialog.id, tag)
        if existing is None:
            raise NotFound(f"dialog {dialog_id} has no tag {tag!r}", field="tag")
        self._record(
            dialog,
            None,
            "tag_removed",
            old_value=tag,
            old_by=existing.created_by,
            old_at=existing.created_at,
        )
        self.repo.remove_tag(dialog.id, tag)
        self.session.flush()
        return self.repo.tags_of([dialog.id])[dialog.id]

    def add_note(self, dialog_id: int, body: NoteIn) -> NoteOut:
        dialog = self._dialog(dialog_id)
        if body.turn is not None:
            self._turn(dialog, body.turn)
        note = self.repo.add(
            DialogNote(
                dialog_id=dialog.id, turn=body.turn, body=body.body, author=self.principal.label
            )
        )
        return NoteOut(
            id=note.id,
            turn=note.turn,
            body=note.body,
            author=note.author,
            created_at=note.created_at,
        )

    def tags(self) -> list[TagCount]:
        return [TagCount(tag=t, dialogs=n) for t, n in self.repo.all_tags()]

    # ---- agreement ----------------------------------------------------------------------
    def reviewers(self) -> list[ReviewerCount]:
        return [ReviewerCount(reviewer=r, label_changes=n) for r, n in self.repo.reviewers()]

    def agreement(self, reviewer_a: str, reviewer_b: str) -> Agreement:
        """Each reviewer's latest label per turn (a replaced label still counts as theirs)."""
        if reviewer_a == reviewer_b:
            raise Conflict("choose two different reviewers", field="reviewer_b")
        reviewers = (reviewer_a, reviewer_b)
        latest: dict[tuple[int, int], dict[str, str | None]] = defaultdict(dict)
        for event in self.repo.label_events_involving(reviewers):
            if event.turn is None:
                continue
            labels = latest[(event.dialog_id, event.turn)]
            # The value an event replaced was its author's label unless they changed it since.
            if event.old_by in reviewers and event.old_by not in labels:
                labels[event.old_by] = event.old_value
            if event.actor in reviewers:
                labels[event.actor] = event.new_value
        pairs = [
            (str(labels[reviewer_a]), str(labels[reviewer_b]))
            for _, labels in sorted(latest.items())
            if labels.get(reviewer_a) is not None and labels.get(reviewer_b) is not None
        ]
        kappa, observed, names, confusion = cohen_kappa(pairs)
        return Agreement(
            reviewer_a=reviewer_a,
            reviewer_b=reviewer_b,
            n_turns=len(pairs),
            observed_agreement=observed,
            kappa=kappa,
            labels=names,
            confusion_matrix=confusion,
        )


def _user_type(meta: Any) -> str | None:
    if isinstance(meta, dict):
        value = meta.get("user_type")
        return str(value) if value is not None else None
    return None
