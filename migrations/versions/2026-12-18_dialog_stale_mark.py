"""dialogs.stale_at: when the stale scan announced the dialog (``dialog.stale``)

The scan sets it with a compare-and-set (``stale_at IS NULL``), so every dialog is announced
once, by one process, whatever the number of replicas; the robot's next request clears it.

Revision ID: 0008_dialog_stale_mark
Revises: 0007_turn_provenance
Create Date: 2026-12-18 19:00:00
"""

from collections.abc import Sequence

import sqlalchemy as sa
from alembic import op

revision: str = "0008_dialog_stale_mark"
down_revision: str | None = "0007_turn_provenance"
branch_labels: str | Sequence[str] | None = None
depends_on: str | Sequence[str] | None = None


def upgrade() -> None:
    op.add_column("dialogs", sa.Column("stale_at", sa.DateTime(timezone=True), nullable=True))


def downgrade() -> None:
    with op.batch_alter_table("dialogs") as batch:
        batch.drop_column("stale_at")
