"""review: cover the dialogs' created_at index with id (date filters read only the index)

Revision ID: 0004_review_created_at_id
Revises: 0003_review_workbench
Create Date: 2026-12-12 13:50:00
"""

from collections.abc import Sequence

from alembic import op

revision: str = "0004_review_created_at_id"
down_revision: str | None = "0003_review_workbench"
branch_labels: str | Sequence[str] | None = None
depends_on: str | Sequence[str] | None = None


def upgrade() -> None:
    op.drop_index("ix_dialogs_created_at", table_name="dialogs")
    op.create_index("ix_dialogs_created_at_id", "dialogs", ["created_at", "id"])


def downgrade() -> None:
    op.drop_index("ix_dialogs_created_at_id", table_name="dialogs")
    op.create_index("ix_dialogs_created_at", "dialogs", ["created_at"])
