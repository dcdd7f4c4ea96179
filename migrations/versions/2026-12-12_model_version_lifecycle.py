"""model versions record their retrain: trigger, data window, timings, gate, iteration, β

Revision ID: 0002_model_version_lifecycle
Revises: 0001_initial
Create Date: 2026-12-12 13:20:00
"""

from collections.abc import Sequence

import sqlalchemy as sa
from alembic import op

revision: str = "0002_model_version_lifecycle"
down_revision: str | None = "0001_initial"
branch_labels: str | Sequence[str] | None = None
depends_on: str | Sequence[str] | None = None


def upgrade() -> None:
    with op.batch_alter_table("model_versions", schema=None) as batch_op:
        batch_op.add_column(sa.Column("trigger", sa.String(length=128), nullable=True))
        batch_op.add_column(sa.Column("data_window", sa.JSON(), nullable=True))
        batch_op.add_column(sa.Column("timings", sa.JSON(), nullable=True))
        batch_op.add_column(sa.Column("gate", sa.JSON(), nullable=True))
        batch_op.add_column(sa.Column("iteration", sa.Integer(), nullable=True))
        batch_op.add_column(sa.Column("dagger_beta", sa.Float(), nullable=True))
        batch_op.add_column(sa.Column("ended_total", sa.Integer(), nullable=True))


def downgrade() -> None:
    with op.batch_alter_table("model_versions", schema=None) as batch_op:
        batch_op.drop_column("ended_total")
        batch_op.drop_column("dagger_beta")
        batch_op.drop_column("iteration")
        batch_op.drop_column("gate")
        batch_op.drop_column("timings")
        batch_op.drop_column("data_window")
        batch_op.drop_column("trigger")
