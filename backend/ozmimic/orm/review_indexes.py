"""Indexes the research workbench's browser needs on the service's tables.

Declared here (not in dialog.py/turn.py) because they exist for the review queries: keyset
pages ordered by id within one filter value, and the "has unlabeled turns" filter, which
a partial index keeps small (only decided turns still waiting for a label).
"""

from __future__ import annotations

from sqlalchemy import Index, and_

from ozmimic.orm.dialog import Dialog
from ozmimic.orm.turn import Turn

DIALOG_ROBOT_ID = Index("ix_dialogs_robot_id", Dialog.robot, Dialog.id)
DIALOG_MODE_ID = Index("ix_dialogs_mode_id", Dialog.mode, Dialog.id)
DIALOG_VERSION_ID = Index("ix_dialogs_model_version_id_id", Dialog.model_version_id, Dialog.id)
# (created_at, id): the date filter's id bounds come from the index alone.
DIALOG_CREATED_AT = Index("ix_dialogs_created_at_id", Dialog.created_at, Dialog.id)
_UNLABELED = and_(Turn.label.is_(None), Turn.act.is_not(None))
TURN_UNLABELED = Index(
    "ix_turns_unlabeled",
    Turn.dialog_id,
    postgresql_where=_UNLABELED,
    sqlite_where=_UNLABELED,
)
