"""The admission gate: a bound on requests in progress, places handed over in order."""

from __future__ import annotations

import asyncio
from collections.abc import Coroutine
from concurrent.futures import ThreadPoolExecutor
from typing import Any, TypeVar

import httpx

from ozmimic.client import retry_after_seconds
from ozmimic.ops.admission import AdmissionGate, counted

T = TypeVar("T")


def run_alone(scenario: Coroutine[Any, Any, T]) -> T:
    """Run a scenario on a loop of its own thread: a test that ran earlier in this
    worker may have left the main thread's loop marked running, and asyncio.run refuses."""
    with ThreadPoolExecutor(max_workers=1) as pool:
        return pool.submit(asyncio.run, scenario).result()


def test_only_api_requests_that_do_work_are_counted() -> None:
    assert counted("/api/v1/dialogs") and counted("/api/v1/dialogs/3/observations")
    assert not counted("/api/v1/dialogs/3/next-action")  # a long-poll sleeps for free
    assert not counted("/api/v1/events")
    for path in ("/health", "/ready", "/metrics", "/", "/assets/index.js"):
        assert not counted(path), path


def test_a_full_gate_hands_places_to_waiters_in_arrival_order() -> None:
    async def scenario() -> list[str]:
        gate = AdmissionGate(limit=1)
        assert await gate.acquire(0)
        assert not await gate.acquire(0)  # full, and not willing to wait
        order: list[str] = []

        async def wait(name: str) -> None:
            if await gate.acquire(5.0):
                order.append(name)

        first = asyncio.create_task(wait("first"))
        await asyncio.sleep(0)
        second = asyncio.create_task(wait("second"))
        await asyncio.sleep(0)
        gate.release()  # to "first", not to whoever asks next
        await first
        assert not await gate.acquire(0)  # still full: the place was handed over
        gate.release()
        await second
        gate.release()
        assert gate.in_flight == 0
        return order

    assert run_alone(scenario()) == ["first", "second"]


def test_a_waiter_gives_up_after_its_wait_and_a_cancelled_one_leaves_no_place_taken() -> None:
    async def scenario() -> None:
        gate = AdmissionGate(limit=1)
        assert await gate.acquire(0)
        assert not await gate.acquire(0.01)  # nobody released in time
        leaving = asyncio.create_task(gate.acquire(5.0))
        await asyncio.sleep(0)
        leaving.cancel()  # the client went away while waiting
        await asyncio.gather(leaving, return_exceptions=True)
        gate.release()
        assert gate.in_flight == 0
        assert await gate.acquire(0)  # the place is free again

    run_alone(scenario())


def test_retry_after_is_read_as_seconds_or_a_date_and_capped() -> None:
    def wait_of(value: str | None) -> float | None:
        headers = {"Retry-After": value} if value is not None else {}
        return retry_after_seconds(httpx.Response(503, headers=headers))

    assert wait_of("2") == 2.0
    assert wait_of(None) is None and wait_of("soon") is None
    assert wait_of("100000") == 60.0
    assert wait_of("Wed, 21 Oct 2015 07:28:00 GMT") == 0.0  # in the past: no wait
