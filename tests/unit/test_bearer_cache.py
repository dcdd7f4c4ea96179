"""The bearer-token cache: entries expire, steady use refreshes them ahead of expiry."""

from __future__ import annotations

import time
from collections.abc import Callable

from ozmimic.auth.bearer_cache import BearerCache, refresh_in_background
from ozmimic.auth.principal import Principal

ROBOT = Principal("token", 1, "kiosk", "robot", robot="r1")


def _run_now(job: Callable[[], None]) -> None:
    job()


def test_an_entry_serves_until_its_ttl_and_then_not() -> None:
    cache = BearerCache()
    cache.put("d", ROBOT, cache.generation, time.monotonic())
    assert cache.get("d", ttl=5.0) is not None
    cache.put("d", ROBOT, cache.generation, time.monotonic() - 6.0)
    assert cache.get("d", ttl=5.0) is None


def test_a_refresh_redates_the_entry_from_when_its_lookup_began() -> None:
    cache = BearerCache()
    cache.put("d", ROBOT, cache.generation, time.monotonic() - 4.0)
    before = time.monotonic()
    refresh_in_background(cache, "d", lambda: ROBOT, _run_now)
    entry = cache.get("d", ttl=5.0)
    assert entry is not None and before <= entry.looked_up_at <= time.monotonic()


def test_a_failed_refresh_drops_the_entry() -> None:
    cache = BearerCache()
    cache.put("d", ROBOT, cache.generation, time.monotonic() - 4.0)

    def revoked() -> Principal:
        raise RuntimeError("bearer token was revoked")

    refresh_in_background(cache, "d", revoked, _run_now)
    assert cache.get("d", ttl=5.0) is None


def test_a_revocation_during_the_refresh_wins() -> None:
    cache = BearerCache()
    cache.put("d", ROBOT, cache.generation, time.monotonic() - 4.0)

    def lookup_raced_by_a_revocation() -> Principal:
        cache.clear()
        return ROBOT

    refresh_in_background(cache, "d", lookup_raced_by_a_revocation, _run_now)
    assert cache.get("d", ttl=5.0) is None


def test_one_refresh_per_token_at_a_time() -> None:
    cache = BearerCache()
    queued: list[Callable[[], None]] = []
    for _ in range(3):
        refresh_in_background(cache, "d", lambda: ROBOT, queued.append)
    assert len(queued) == 1
    queued[0]()
    refresh_in_background(cache, "d", lambda: ROBOT, queued.append)
    assert len(queued) == 2
