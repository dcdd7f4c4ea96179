"""review workbench: annotation history, tags, notes, dialog exclusion, browse indexes

Revision ID: 0003_review_workbench
Revises: 0002_model_version_lifecycle
Create Date: 2026-12-12 13:30:00
"""

from collections.abc import Sequence

import sqlalchemy as sa
from alembic import op

revision: str = "0003_review_workbench"
down_revision: str | None = "0002_model_version_lifecycle"
branch_labels: str | Sequence[str] | None = None
depends_on: str | Sequence[str] | None = None

UNLABELED = sa.text("label IS NULL AND act IS NOT NULL")


def upgrade() -> None:
    op.create_table(
        "annotation_events",
        sa.Column("id", sa.Integer(), nullable=False),
        sa.Column("dialog_id", sa.Integer(), nullable=False),
        sa.Column("turn", sa.Integer(), nullable=True),
        sa.Column("field", sa.String(length=32), nullable=False),
        sa.Column("old_value", sa.JSON(), nullable=True),
        sa.Column("new_value", sa.JSON(), nullable=True),
        sa.Column("old_by", sa.String(length=128), nullable=True),
        sa.Column("old_at", sa.DateTime(timezone=True), nullable=True),
        sa.Column("actor", sa.String(length=128), nullable=False),
        sa.Column("at", sa.DateTime(timezone=True), nullable=False),
        sa.Column("reason", sa.String(length=512), nullable=True),
        sa.ForeignKeyConstraint(
            ["dialog_id"],
            ["dialogs.id"],
            name=op.f("fk_annotation_events_dialog_id_dialogs"),
            ondelete="CASCADE",
        ),
        sa.PrimaryKeyConstraint("id", name=op.f("pk_annotation_events")),
    )
    op.create_index(
        "ix_annotation_events_dialog_turn", "annotation_events", ["dialog_id", "turn", "id"]
    )
    op.create_index("ix_annotation_events_actor", "annotation_events", ["actor", "field"])
    op.create_index("ix_annotation_events_old_by", "annotation_events", ["old_by", "field"])

    op.create_table(
        "dialog_tags",
        sa.Column("id", sa.Integer(), nullable=False),
        sa.Column("dialog_id", sa.Integer(), nullable=False),
        sa.Column("tag", sa.String(length=64), nullable=False),
        sa.Column("created_by", sa.String(length=128), nullable=False),
        sa.Column("created_at", sa.DateTime(timezone=True), nullable=False),
        sa.ForeignKeyConstraint(
            ["dialog_id"],
            ["dialogs.id"],
            name=op.f("fk_dialog_tags_dialog_id_dialogs"),
            ondelete="CASCADE",
        ),
        sa.PrimaryKeyConstraint("id", name=op.f("pk_dialog_tags")),
        sa.UniqueConstraint("dialog_id", "tag", name=op.f("uq_dialog_tags_dialog_id_tag")),
    )
    op.create_index("ix_dialog_tags_tag_dialog", "dialog_tags", ["tag", "dialog_id"])

    op.create_table(
        "dialog_notes",
        sa.Column("id", sa.Integer(), nullable=False),
        sa.Column("dialog_id", sa.Integer(), nullable=False),
        sa.Column("turn", sa.Integer(), nullable=True),
        sa.Column("body", sa.Text(), nullable=False),
        sa.Column("author", sa.String(length=128), nullable=False),
        sa.Column("created_at", sa.DateTime(timezone=True), nullable=False),
        sa.ForeignKeyConstraint(
            ["dialog_id"],
            ["dialogs.id"],
            name=op.f("fk_dialog_notes_dialog_id_dialogs"),
            ondelete="CASCADE",
        ),
        sa.PrimaryKeyConstraint("id", name=op.f("pk_dialog_notes")),
    )
    op.create_index(op.f("ix_dialog_notes_dialog_id"), "dialog_notes", ["dialog_id"])

    with op.batch_alter_table("dialogs", schema=None) as batch_op:
        batch_op.add_column(
            sa.Column("excluded", sa.Boolean(), server_default=sa.false(), nullable=False)
        )
    op.create_index("ix_dialogs_robot_id", "dialogs", ["robot", "id"])
    op.create_index("ix_dialogs_mode_id", "dialogs", ["mode", "id"])
    op.create_index("ix_dialogs_model_version_id_id", "dialogs", ["model_version_id", "id"])
    op.create_index("ix_dialogs_created_at", "dialogs", ["created_at"])
    op.create_index(
        "ix_turns_unlabeled",
        "turns",
        ["dialog_id"],
        postgresql_where=UNLABELED,
        sqlite_where=UNLABELED,
    )


def downgrade() -> None:
    op.drop_index("ix_turns_unlabeled", table_name="turns")
    op.drop_index("ix_dialogs_created_at", table_name="dialogs")
    op.drop_index("ix_dialogs_model_version_id_id", table_name="dialogs")
    op.drop_index("ix_dialogs_mode_id", table_name="dialogs")
    op.drop_index("ix_dialogs_robot_id", table_name="dialogs")
    with op.batch_alter_table("dialogs", schema=None) as batch_op:
        batch_op.drop_column("excluded")
    op.drop_index(op.f("ix_dialog_notes_dialog_id"), table_name="dialog_notes")
    op.drop_table("dialog_notes")
    op.drop_index("ix_dialog_tags_tag_dialog", table_name="dialog_tags")
    op.drop_table("dialog_tags")
    op.drop_index("ix_annotation_events_old_by", table_name="annotation_events")
    op.drop_index("ix_annotation_events_actor", table_name="annotation_events")
    op.drop_index("ix_annotation_events_dialog_turn", table_name="annotation_events")
    op.drop_table("annotation_events")
