"""turns: the mode in force and who decided (provenance); supervised proposals with a
stored deadline and hold; dialogs: when the robot was last heard from (stale dialogs)

- ``turns.mode``: the dialog's mode when the turn's act was decided (a mode switch acts on
  the current turn; earlier turns keep theirs). Backfilled from the dialog's mode.
- ``turns.provenance``: who decided the act: ``wizard`` (a click), ``accept`` (the wizard
  explicitly accepted the suggestion), ``deadline`` (a supervised proposal nobody
  overrode), ``policy`` (autonomous), ``coin`` (dagger: the β coin gave the turn to the
  policy). Backfilled: ``wizard`` for ``source = 'wizard'``, else ``policy``.
- ``turns.proposal_deadline`` / ``turns.held``: a supervised turn's proposal commits at
  its deadline unless a wizard decided or held it first; indexed for the deadline scan.
- ``dialogs.last_activity_at``: the last time the robot posted anything (or the dialog
  opened); a dialog silent for longer than ``OZMIMIC_STALE_AFTER_SECONDS`` is stale.

Revision ID: 0007_turn_provenance
Revises: 0006_token_owners
Create Date: 2026-12-18 18:15:00
"""

from collections.abc import Sequence

import sqlalchemy as sa
from alembic import op

revision: str = "0007_turn_provenance"
down_revision: str | None = "0006_token_owners"
branch_labels: str | Sequence[str] | None = None
depends_on: str | Sequence[str] | None = None


def upgrade() -> None:
    op.add_column("turns", sa.Column("mode", sa.String(length=16), nullable=True))
    op.add_column("turns", sa.Column("provenance", sa.String(length=16), nullable=True))
    op.add_column(
        "turns", sa.Column("proposal_deadline", sa.DateTime(timezone=True), nullable=True)
    )
    op.add_column(
        "turns",
        sa.Column("held", sa.Boolean(), nullable=False, server_default=sa.false()),
    )
    op.create_index("ix_turns_proposal_deadline", "turns", ["proposal_deadline"])
    op.add_column(
        "dialogs", sa.Column("last_activity_at", sa.DateTime(timezone=True), nullable=True)
    )
    op.execute(
        "UPDATE turns SET mode = (SELECT dialogs.mode FROM dialogs "
        "WHERE dialogs.id = turns.dialog_id) WHERE act IS NOT NULL"
    )
    op.execute(
        "UPDATE turns SET provenance = CASE WHEN source = 'wizard' THEN 'wizard' "
        "ELSE 'policy' END WHERE act IS NOT NULL"
    )
    op.execute(
        "UPDATE dialogs SET last_activity_at = COALESCE("
        "(SELECT MAX(turns.observed_at) FROM turns WHERE turns.dialog_id = dialogs.id), "
        "created_at)"
    )


def downgrade() -> None:
    with op.batch_alter_table("dialogs") as batch:
        batch.drop_column("last_activity_at")
    op.drop_index("ix_turns_proposal_deadline", table_name="turns")
    with op.batch_alter_table("turns") as batch:
        batch.drop_column("held")
        batch.drop_column("proposal_deadline")
        batch.drop_column("provenance")
        batch.drop_column("mode")
