"""dialogs: the digest of the JSONL record a dialog was imported from (re-imports skip it)

Revision ID: 0005_dialog_import_digest
Revises: 0004_review_created_at_id
Create Date: 2026-12-15 19:55:00
"""

from collections.abc import Sequence

import sqlalchemy as sa
from alembic import op

revision: str = "0005_dialog_import_digest"
down_revision: str | None = "0004_review_created_at_id"
branch_labels: str | Sequence[str] | None = None
depends_on: str | Sequence[str] | None = None


def upgrade() -> None:
    op.add_column("dialogs", sa.Column("import_digest", sa.String(length=64), nullable=True))
    op.create_index("ix_dialogs_import_digest", "dialogs", ["import_digest"], unique=True)


def downgrade() -> None:
    op.drop_index("ix_dialogs_import_digest", table_name="dialogs")
    with op.batch_alter_table("dialogs") as batch:
        batch.drop_column("import_digest")
