"""Principals of recently used bearer tokens, so a robot's turn does not pay for a lookup.

Robots send the same token on every request; looking it up costs a read transaction and a
trip to the threadpool each time. An entry lives ``ttl`` seconds (``OZMIMIC_AUTH_CACHE_SECONDS``)
and a revocation in this process drops every entry when it commits, so here a revoked token
fails at once; a revocation made by another process takes effect within ``ttl``.

An entry used after half its life is looked up again in the background while it keeps
serving, so a token in steady use never waits for a lookup, and the answer it gets is never
older than ``ttl``: an entry is dated from the moment its lookup began.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable
from dataclasses import dataclass

from ozmimic.auth.principal import Principal


@dataclass(frozen=True)
class CachedPrincipal:
    principal: Principal
    looked_up_at: float  # time.monotonic() when the lookup began

    def age(self) -> float:
        return time.monotonic() - self.looked_up_at


class BearerCache:
    def __init__(self) -> None:
        self._entries: dict[str, CachedPrincipal] = {}
        self._refreshing: set[str] = set()
        self._generation = 0
        self._lock = threading.Lock()

    @property
    def generation(self) -> int:
        """Read before a lookup and pass to ``put``: a revocation in between wins."""
        return self._generation

    def get(self, digest: str, ttl: float) -> CachedPrincipal | None:
        entry = self._entries.get(digest)
        if entry is None or entry.age() > ttl:
            return None
        return entry

    def put(self, digest: str, principal: Principal, generation: int, looked_up_at: float) -> None:
        with self._lock:
            if generation != self._generation:
                return
            if len(self._entries) >= 10_000:  # tokens are few; bound it anyway
                self._entries.clear()
            self._entries[digest] = CachedPrincipal(principal, looked_up_at)

    def drop(self, digest: str, generation: int) -> None:
        """Forget one token (its background lookup failed)."""
        with self._lock:
            if generation == self._generation:
                self._entries.pop(digest, None)

    def claim_refresh(self, digest: str) -> bool:
        """True for exactly one caller until ``refresh_done``: one lookup per token at a time."""
        with self._lock:
            if digest in self._refreshing:
                return False
            self._refreshing.add(digest)
            return True

    def refresh_done(self, digest: str) -> None:
        with self._lock:
            self._refreshing.discard(digest)

    def clear(self) -> None:
        with self._lock:
            self._generation += 1
            self._entries.clear()


def refresh_in_background(
    cache: BearerCache,
    digest: str,
    lookup: Callable[[], Principal],
    submit: Callable[[Callable[[], None]], object],
) -> None:
    """Look ``digest`` up again off the request path; a failed lookup drops the entry."""
    if not cache.claim_refresh(digest):
        return
    generation, started = cache.generation, time.monotonic()

    def refresh() -> None:
        try:
            principal = lookup()
        except Exception:  # revoked, unknown or unreachable: the next request looks it up
            cache.drop(digest, generation)
        else:
            cache.put(digest, principal, generation, started)
        finally:
            cache.refresh_done(digest)

    try:
        submit(refresh)
    except BaseException:
        cache.refresh_done(digest)
        raise


# One per process: revocations clear it from the auth service, which has no app at hand.
BEARER_CACHE = BearerCache()
