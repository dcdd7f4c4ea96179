"""Cross-process mutual exclusion for first-start work (migrations, seeding).

Replicas started together on one PostgreSQL database (``docker compose up``) would each see
an empty database and each migrate or seed it. A transaction-level advisory lock makes the
later ones wait and then find the work done. SQLite needs none: its writers begin with
``BEGIN IMMEDIATE`` and so already run one at a time.
"""

from __future__ import annotations

from sqlalchemy import Connection, text
from sqlalchemy.orm import Session

MIGRATE_LOCK = 0x6F7A6D67  # "ozmg"
SEED_LOCK = 0x6F7A7365  # "ozse"


def lock_until_commit(bind: Session | Connection, key: int) -> None:
    """Hold advisory lock ``key`` until the current transaction ends (PostgreSQL only)."""
    connection = bind.connection() if isinstance(bind, Session) else bind
    if connection.dialect.name == "postgresql":
        connection.execute(text("SELECT pg_advisory_xact_lock(:key)"), {"key": key})
