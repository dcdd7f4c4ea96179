"""Stored answers for ``Idempotency-Key`` requests, written in the change's own transaction."""

from __future__ import annotations

import hashlib
import json
from dataclasses import dataclass
from typing import Any

from sqlalchemy.orm import Session

from ozmimic.auth.principal import Principal
from ozmimic.dialogs.repository import IdempotencyRepository, StoredAnswer
from ozmimic.errors import InvalidInput

MAX_KEY_LENGTH = 200


@dataclass(frozen=True)
class IdempotentRequest:
    """A request that carries a key; ``None`` key means the caller opted out."""

    principal: Principal
    key: str | None
    method: str
    path: str
    body: dict[str, Any]

    @property
    def digest(self) -> str:
        canonical = json.dumps([self.method, self.path, self.body], sort_keys=True, default=str)
        return hashlib.sha256(canonical.encode()).hexdigest()

    @property
    def lookup(self) -> tuple[str, str] | None:
        """(scope, key) to read a stored answer with, or None without a key."""
        return None if self.key is None else (self.principal.scope, self.key)

    def replay(self, session: Session) -> tuple[int, dict[str, Any]] | None:
        """The stored (status, body) of an earlier identical request with this key."""
        if self.key is None:
            return None
        return self.replay_of(IdempotencyRepository(session).find(self.principal.scope, self.key))

    def replay_of(self, record: StoredAnswer | None) -> tuple[int, dict[str, Any]] | None:
        """``record``: what was stored for this key (read with the request's other rows)."""
        if record is None:
            return None
        if record.request_hash != self.digest:
            raise InvalidInput(
                "this Idempotency-Key was already used for a different request",
                field="Idempotency-Key",
            )
        return record.status_code, record.response

    def remember(self, session: Session, status_code: int, response: dict[str, Any]) -> None:
        if self.key is None:
            return
        IdempotencyRepository(session).add(
            scope=self.principal.scope,
            key=self.key,
            method=self.method,
            path=self.path,
            request_hash=self.digest,
            status_code=status_code,
            response=response,
        )


def check_key(key: str | None) -> str | None:
    if key is None:
        return None
    key = key.strip()
    if not key or len(key) > MAX_KEY_LENGTH or not key.isprintable():
        raise InvalidInput(
            f"Idempotency-Key must be 1..{MAX_KEY_LENGTH} printable characters",
            field="Idempotency-Key",
        )
    return key
