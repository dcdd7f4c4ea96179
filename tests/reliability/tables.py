"""Read every row of every table, to compare databases exactly (backups, fault tests)."""

from __future__ import annotations

from typing import Any

from sqlalchemy import MetaData, func, select

from ozmimic.db import make_engine
from ozmimic.orm import Turn


def snapshot(database_url: str) -> dict[str, list[tuple[Any, ...]]]:
    """{table: rows ordered by every column}, alembic_version included."""
    engine = make_engine(database_url)
    try:
        metadata = MetaData()
        metadata.reflect(engine)
        result: dict[str, list[tuple[Any, ...]]] = {}
        with engine.connect() as connection:
            for name, table in sorted(metadata.tables.items()):
                columns = list(table.columns)
                # JSON columns have no ordering operator on PostgreSQL: sort in Python.
                rows = connection.execute(select(*columns)).all()
                result[name] = sorted((tuple(row) for row in rows), key=repr)
        return result
    finally:
        engine.dispose()


def turn_counts(database_url: str) -> dict[int, list[int]]:
    """{dialog id: its turn numbers in order} straight from the turns table."""
    engine = make_engine(database_url)
    try:
        with engine.connect() as connection:
            rows = connection.execute(
                select(Turn.dialog_id, Turn.turn).order_by(Turn.dialog_id, Turn.turn)
            ).all()
            duplicates = connection.execute(
                select(Turn.dialog_id, Turn.turn, func.count())
                .group_by(Turn.dialog_id, Turn.turn)
                .having(func.count() > 1)
            ).all()
        assert not duplicates, f"turns stored twice: {duplicates}"
        by_dialog: dict[int, list[int]] = {}
        for dialog_id, number in rows:
            by_dialog.setdefault(dialog_id, []).append(number)
        return by_dialog
    finally:
        engine.dispose()
