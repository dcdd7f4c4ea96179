"""Migration 0006 gives every token made before it an owner (docs/operations.md)."""

from __future__ import annotations

from pathlib import Path

import pytest
from sqlalchemy import text
from sqlalchemy.exc import IntegrityError
from tests.fixtures.database import fresh_database

from ozmimic.db import make_engine
from ozmimic.db.migrate import upgrade

BEFORE = "0005_dialog_import_digest"
NOW = "2026-12-18 10:00:00"


def _insert_token(connection: object, token_id: int, role: str, robot: str | None) -> None:
    connection.execute(  # type: ignore[attr-defined]
        text(
            "INSERT INTO api_tokens (id, name, role, robot, token_hash, prefix, created_at) "
            "VALUES (:id, :name, :role, :robot, :hash, 'ozm_abcd', :now)"
        ),
        {
            "id": token_id,
            "name": f"t{token_id}",
            "role": role,
            "robot": robot,
            "hash": f"{token_id:064d}",
            "now": NOW,
        },
    )


def _created(connection: object, token_id: int, actor: str) -> None:
    connection.execute(  # type: ignore[attr-defined]
        text(
            "INSERT INTO audit_log (at, actor, action, target, detail) "
            "VALUES (:now, :actor, 'token.create', :target, '{}')"
        ),
        {"now": NOW, "actor": actor, "target": f"token:{token_id}"},
    )


def _user(connection: object, user_id: int, name: str, role: str) -> None:
    connection.execute(  # type: ignore[attr-defined]
        text(
            "INSERT INTO users (id, username, password_hash, role, is_active, created_at) "
            "VALUES (:id, :name, 'x', :role, true, :now)"
        ),
        {"id": user_id, "name": name, "role": role, "now": NOW},
    )


def test_old_tokens_get_the_owner_the_audit_log_names_else_the_first_admin(
    backend: str, tmp_path: Path
) -> None:
    with fresh_database(backend, tmp_path, migrate=False) as url:
        upgrade(url, BEFORE)
        engine = make_engine(url)
        try:
            with engine.begin() as connection:
                _user(connection, 1, "root", "admin")
                _user(connection, 2, "ada", "admin")
                _user(connection, 3, "wiz", "wizard")
                _insert_token(connection, 10, "robot", "kiosk-1")  # robot: its robot's
                _insert_token(connection, 11, "researcher", None)  # by ada's login
                _created(connection, 11, "admin:ada")
                _insert_token(connection, 12, "wizard", None)  # by the CLI
                _created(connection, 12, "cli")
                _insert_token(connection, 13, "admin", None)  # no audit entry at all
                _insert_token(connection, 14, "wizard", None)  # by a token named like nobody
                _created(connection, 14, "admin:ops-token")
            upgrade(url)
            with engine.connect() as connection:
                rows = connection.execute(
                    text("SELECT id, user_id, created_by FROM api_tokens ORDER BY id")
                ).all()
                assert [tuple(r) for r in rows] == [
                    (10, None, None),
                    (11, 2, "admin:ada"),
                    (12, 1, "cli"),
                    (13, 1, None),
                    (14, 1, "admin:ops-token"),
                ]
            # From now on the database itself refuses a person's token without a person.
            with pytest.raises(IntegrityError), engine.begin() as connection:
                _insert_token(connection, 20, "wizard", None)
            with pytest.raises(IntegrityError), engine.begin() as connection:
                connection.execute(text("UPDATE api_tokens SET user_id = 3 WHERE id = 10"))
        finally:
            engine.dispose()


def test_with_no_admin_to_own_them_old_tokens_are_deleted_and_audited(
    backend: str, tmp_path: Path
) -> None:
    with fresh_database(backend, tmp_path, migrate=False) as url:
        upgrade(url, BEFORE)
        engine = make_engine(url)
        try:
            with engine.begin() as connection:
                _insert_token(connection, 1, "admin", None)
                _insert_token(connection, 2, "robot", "kiosk-1")
            upgrade(url)
            with engine.connect() as connection:
                ids = connection.execute(text("SELECT id FROM api_tokens")).scalars().all()
                assert list(ids) == [2]
                entry = connection.execute(
                    text(
                        "SELECT actor, target FROM audit_log WHERE action = 'token.deleted_unowned'"
                    )
                ).one()
                assert tuple(entry) == ("migration", "token:1")
        finally:
            engine.dispose()
