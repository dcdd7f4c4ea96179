"""api_tokens: every token has an owner (a person, or for robot tokens the robot)

Until now token creation never set ``api_tokens.user_id``, so a person's tokens outlived
their account. From here on a robot token belongs to its robot (``user_id`` NULL) and every
other token to a person, which the ``ck_api_tokens_owner`` constraint holds.

Backfill of the tokens made before:
- robot tokens stay robot-owned (``user_id`` NULL);
- any other token goes to the person whose login created it, read from its ``token.create``
  audit entry (actor ``<role>:<username>``) when that names an existing user;
- otherwise (made by the CLI, a script token, or an unknown actor) to the oldest admin
  account: the one ``ozmimic serve`` created, which could have made it;
- with no admin account at all nobody can answer for such a token: it is deleted, with a
  ``token.deleted_unowned`` audit entry naming it.
``created_by`` is the audit entry's actor where there is one.

Revision ID: 0006_token_owners
Revises: 0005_dialog_import_digest
Create Date: 2026-12-18 14:30:00
"""

from collections.abc import Sequence
from datetime import UTC, datetime

import sqlalchemy as sa
from alembic import op

revision: str = "0006_token_owners"
down_revision: str | None = "0005_dialog_import_digest"
branch_labels: str | Sequence[str] | None = None
depends_on: str | Sequence[str] | None = None

_tokens = sa.table(
    "api_tokens",
    sa.column("id", sa.Integer),
    sa.column("name", sa.String),
    sa.column("role", sa.String),
    sa.column("user_id", sa.Integer),
    sa.column("created_by", sa.String),
)
_users = sa.table(
    "users",
    sa.column("id", sa.Integer),
    sa.column("username", sa.String),
    sa.column("role", sa.String),
)
_audit = sa.table(
    "audit_log",
    sa.column("id", sa.Integer),
    sa.column("at", sa.DateTime(timezone=True)),
    sa.column("actor", sa.String),
    sa.column("action", sa.String),
    sa.column("target", sa.String),
    sa.column("detail", sa.JSON),
)


def _backfill(connection: sa.Connection) -> None:
    users: dict[str, int] = {
        name: id_ for name, id_ in connection.execute(sa.select(_users.c.username, _users.c.id))
    }
    first_admin = connection.scalar(
        sa.select(_users.c.id).where(_users.c.role == "admin").order_by(_users.c.id).limit(1)
    )
    creators = {
        target: actor
        for target, actor in connection.execute(
            sa.select(_audit.c.target, _audit.c.actor)
            .where(_audit.c.action == "token.create")
            .order_by(_audit.c.id)
        )
    }
    # A robot token never had a person behind it; make that explicit before the constraint.
    connection.execute(sa.update(_tokens).where(_tokens.c.role == "robot").values(user_id=None))
    rows = connection.execute(sa.select(_tokens.c.id, _tokens.c.name, _tokens.c.role)).all()
    for token_id, name, role in rows:
        actor = creators.get(f"token:{token_id}")
        values: dict[str, object] = {"created_by": actor}
        if role != "robot":
            _, _, username = (actor or "").partition(":")
            owner = users.get(username) if username else None
            owner = owner if owner is not None else first_admin
            if owner is None:
                connection.execute(sa.delete(_tokens).where(_tokens.c.id == token_id))
                connection.execute(
                    sa.insert(_audit).values(
                        at=datetime.now(UTC),
                        actor="migration",
                        action="token.deleted_unowned",
                        target=f"token:{token_id}",
                        detail={"name": name, "role": role, "why": "no admin account to own it"},
                    )
                )
                continue
            values["user_id"] = owner
        connection.execute(sa.update(_tokens).where(_tokens.c.id == token_id).values(**values))


def upgrade() -> None:
    op.add_column("api_tokens", sa.Column("created_by", sa.String(length=128), nullable=True))
    op.create_index("ix_api_tokens_user_id", "api_tokens", ["user_id"])
    _backfill(op.get_bind())
    # SQLite cannot add a constraint in place: batch mode copies the (small) table.
    with op.batch_alter_table("api_tokens") as batch:
        batch.create_check_constraint(
            op.f("ck_api_tokens_owner"), "(role = 'robot') = (user_id IS NULL)"
        )


def downgrade() -> None:
    with op.batch_alter_table("api_tokens") as batch:
        batch.drop_constraint(op.f("ck_api_tokens_owner"), type_="check")
    op.drop_index("ix_api_tokens_user_id", table_name="api_tokens")
    with op.batch_alter_table("api_tokens") as batch:
        batch.drop_column("created_by")
