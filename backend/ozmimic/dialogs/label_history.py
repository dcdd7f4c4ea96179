"""The label history other areas write to when they change a turn's label or exclusion.

The turn loop's own label endpoint (PUT /api/v1/dialogs/{id}/turns/{n}/label) calls this,
so the workbench's history shows every change, whichever API made it.
"""

from __future__ import annotations

from sqlalchemy.orm import Session

from ozmimic.db.base import utcnow
from ozmimic.orm import AnnotationEvent, Turn


def record_turn_change(
    session: Session,
    turn: Turn,
    actor: str,
    *,
    label: str | None,
    reason: str | None,
    excluded: bool | None,
) -> None:
    """Append the events for setting `label` (and `excluded`, if given) on `turn`.

    Call before the turn is changed: the current values are what the events keep.
    """
    now = utcnow()
    session.add(
        AnnotationEvent(
            dialog_id=turn.dialog_id,
            turn=turn.turn,
            field="label",
            old_value=turn.label,
            new_value=label,
            old_by=turn.label_by,
            old_at=turn.label_at,
            actor=actor,
            at=now,
            reason=reason,
        )
    )
    if excluded is not None and excluded != bool(turn.excluded):
        session.add(
            AnnotationEvent(
                dialog_id=turn.dialog_id,
                turn=turn.turn,
                field="excluded",
                old_value=bool(turn.excluded),
                new_value=excluded,
                actor=actor,
                at=now,
                reason=reason,
            )
        )
