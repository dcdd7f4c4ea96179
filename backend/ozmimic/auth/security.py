"""Password hashing (argon2), random tokens, and their stored sha256 digests."""

from __future__ import annotations

import hashlib
import hmac
import secrets
from functools import cache

from argon2 import PasswordHasher
from argon2.exceptions import InvalidHashError, VerificationError

TOKEN_PREFIX = "ozm_"
_hasher = PasswordHasher()


@cache
def _dummy_hash() -> str:
    # Verifying against this keeps unknown usernames as slow as wrong passwords.
    return _hasher.hash("not-a-real-password")


def hash_password(password: str) -> str:
    return _hasher.hash(password)


def verify_password(password_hash: str | None, password: str) -> bool:
    try:
        return (
            _hasher.verify(password_hash or _dummy_hash(), password) and password_hash is not None
        )
    except (VerificationError, InvalidHashError):
        return False


def new_token() -> str:
    return TOKEN_PREFIX + secrets.token_urlsafe(32)


def token_digest(token: str) -> str:
    return hashlib.sha256(token.encode()).hexdigest()


def csrf_token_for(secret_key: str, session_digest: str) -> str:
    """The CSRF token is bound to the session (signed double-submit), so it cannot be planted."""
    return hmac.new(secret_key.encode(), session_digest.encode(), hashlib.sha256).hexdigest()


def random_password() -> str:
    return secrets.token_urlsafe(12)
