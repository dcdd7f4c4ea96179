"""Declarative base with a fixed constraint naming convention (migrations depend on it)."""

from __future__ import annotations

from datetime import UTC, datetime
from typing import Any

from sqlalchemy import DateTime, MetaData, event
from sqlalchemy import inspect as sa_inspect
from sqlalchemy.orm import DeclarativeBase

NAMING_CONVENTION = {
    "ix": "ix_%(column_0_label)s",
    "uq": "uq_%(table_name)s_%(column_0_N_name)s",
    "ck": "ck_%(table_name)s_%(constraint_name)s",
    "fk": "fk_%(table_name)s_%(column_0_name)s_%(referred_table_name)s",
    "pk": "pk_%(table_name)s",
}


class Base(DeclarativeBase):
    """Base of every table; its metadata is what Alembic compares against."""

    metadata = MetaData(naming_convention=NAMING_CONVENTION)


def utcnow() -> datetime:
    return datetime.now(UTC)


def aware(moment: datetime) -> datetime:
    """SQLite returns naive datetimes for timezone=True columns; they were stored as UTC."""
    return moment if moment.tzinfo else moment.replace(tzinfo=UTC)


# SQLite stores timestamps without their zone, so rows come back naive though they were
# written in UTC; answered as-is they would read as local time ("…T14:04:59", not RFC 3339).
# Every timezone-aware column is made aware again as rows load, in one place for all tables.
_AWARE_COLUMNS: dict[type, tuple[str, ...]] = {}


def _aware_columns(cls: type) -> tuple[str, ...]:
    keys = _AWARE_COLUMNS.get(cls)
    if keys is None:
        mapper: Any = sa_inspect(cls)
        keys = tuple(
            attr.key
            for attr in mapper.column_attrs
            if isinstance(attr.columns[0].type, DateTime) and attr.columns[0].type.timezone
        )
        _AWARE_COLUMNS[cls] = keys
    return keys


def _restore_utc(target: Any, *_: Any) -> None:
    state = target.__dict__
    for key in _aware_columns(type(target)):
        value = state.get(key)
        if isinstance(value, datetime) and value.tzinfo is None:
            state[key] = value.replace(tzinfo=UTC)


event.listen(Base, "load", _restore_utc, propagate=True)
event.listen(Base, "refresh", _restore_utc, propagate=True)
