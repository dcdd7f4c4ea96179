"""First-start data: the admin account (never a default password) and model version 1."""

from __future__ import annotations

from sqlalchemy.orm import Session

from ozmimic.auth import service as auth_service
from ozmimic.auth.security import random_password
from ozmimic.db.advisory import SEED_LOCK, lock_until_commit
from ozmimic.settings import Settings


def ensure_admin(session: Session, settings: Settings) -> str | None:
    """Create user ``admin`` if no admin exists; returns the password if it was generated."""
    lock_until_commit(session, SEED_LOCK)
    if auth_service.admin_exists(session):
        return None
    password = settings.admin_password or random_password()
    auth_service.create_user(session, "admin", password, "admin", actor="system")
    return None if settings.admin_password else password
