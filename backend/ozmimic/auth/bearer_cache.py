"""Principals of recently used bearer tokens, so a robot's turn does not pay for a lookup.

Robots send the same token on every request; looking it up costs a read transaction and a
trip to the threadpool each time. An entry lives ``ttl`` seconds (``OZMIMIC_AUTH_CACHE_SECONDS``)
and a revocation in this process drops every entry when it commits, so here a revoked token
fails at once; a revocation made by another process takes effect within ``ttl``.
"""

from __future__ import annotations

import threading
import time

from ozmimic.auth.principal import Principal


class BearerCache:
    def __init__(self) -> None:
        self._entries: dict[str, tuple[Principal, float]] = {}
        self._generation = 0
        self._lock = threading.Lock()

    @property
    def generation(self) -> int:
        """Read before a lookup and pass to ``put``: a revocation in between wins."""
        return self._generation

    def get(self, digest: str, ttl: float) -> Principal | None:
        entry = self._entries.get(digest)
        if entry is None or time.monotonic() - entry[1] > ttl:
            return None
        return entry[0]

    def put(self, digest: str, principal: Principal, generation: int) -> None:
        with self._lock:
            if generation != self._generation:
                return
            if len(self._entries) >= 10_000:  # tokens are few; bound it anyway
                self._entries.clear()
            self._entries[digest] = (principal, time.monotonic())

    def clear(self) -> None:
        with self._lock:
            self._generation += 1
            self._entries.clear()


# One per process: revocations clear it from the auth service, which has no app at hand.
BEARER_CACHE = BearerCache()
