"""Admission control: under overload a request is answered 503 with Retry-After, soon.

Without a bound, more robots than a process can serve make every request wait longer (in
the threadpool, for the SQLite writer, for the event loop) until clients time out and
retry into the same queue: a hang, not an answer. Here at most ``OZMIMIC_MAX_IN_FLIGHT``
API requests are in progress per process; one more waits, first come first served, up to
``OZMIMIC_ADMISSION_WAIT_SECONDS`` for a place, and is otherwise answered at once with 503
``overloaded`` and ``Retry-After: OZMIMIC_OVERLOAD_RETRY_AFTER_SECONDS``. Nothing of such a
request has run, so any client may retry it (``ozmimic.client`` does, after Retry-After).

Not counted, because they cost nothing while they wait or must answer under load: the
robot's long-poll for its act (``…/next-action``), the event stream, and everything
outside ``/api/`` (``/health``, ``/ready``, ``/metrics``, the console's files). Below the
bound the cost is a counter and a comparison per request.
"""

from __future__ import annotations

import asyncio
import contextlib
import json
from collections import deque

from starlette.types import ASGIApp, Receive, Scope, Send

from ozmimic.ops.metrics import OVERLOAD_REJECTIONS

API_PREFIX = "/api/"
EVENTS_PATH = "/api/v1/events"
LONG_POLL_SUFFIX = "/next-action"


def counted(path: str) -> bool:
    return (
        path.startswith(API_PREFIX) and path != EVENTS_PATH and not path.endswith(LONG_POLL_SUFFIX)
    )


class AdmissionGate:
    """At most ``limit`` holders; waiters get a place in arrival order (event loop only)."""

    def __init__(self, limit: int) -> None:
        self.limit = limit
        self.in_flight = 0
        self._waiters: deque[asyncio.Future[bool]] = deque()

    async def acquire(self, wait_seconds: float) -> bool:
        """True with a place (call ``release`` after), False when none came in time."""
        if self.in_flight < self.limit and not self._waiters:
            self.in_flight += 1
            return True
        if wait_seconds <= 0:
            return False
        loop = asyncio.get_running_loop()
        place: asyncio.Future[bool] = loop.create_future()
        self._waiters.append(place)
        timer = loop.call_later(wait_seconds, self._expire, place)
        try:
            return await place
        except BaseException:
            # Cancelled (the client left) just as a place was handed over: pass it on.
            if place.done() and not place.cancelled() and place.result():
                self.release()
            raise
        finally:
            timer.cancel()
            if not place.done():
                place.cancel()
                self._forget(place)

    def release(self) -> None:
        # A place is handed to the oldest live waiter, so in_flight never dips below the
        # bound while someone waits (a newcomer cannot overtake the queue).
        while self._waiters:
            place = self._waiters.popleft()
            if not place.done():
                place.set_result(True)
                return
        self.in_flight -= 1

    def _expire(self, place: asyncio.Future[bool]) -> None:
        if not place.done():
            place.set_result(False)
            self._forget(place)

    def _forget(self, place: asyncio.Future[bool]) -> None:
        with contextlib.suppress(ValueError):  # already handed a place, or expired
            self._waiters.remove(place)


class AdmissionMiddleware:
    """Bounds the API requests in progress in this process (see the module docstring)."""

    def __init__(
        self, app: ASGIApp, max_in_flight: int, wait_seconds: float, retry_after_seconds: int
    ) -> None:
        self.app = app
        self.gate = AdmissionGate(max_in_flight)
        self.wait_seconds = wait_seconds
        self.retry_after = str(retry_after_seconds)

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] != "http" or not counted(scope.get("path", "")):
            await self.app(scope, receive, send)
            return
        if not await self.gate.acquire(self.wait_seconds):
            await self._refuse(send)
            return
        try:
            await self.app(scope, receive, send)
        finally:
            self.gate.release()

    async def _refuse(self, send: Send) -> None:
        OVERLOAD_REJECTIONS.inc()
        message = (
            f"the server is at capacity ({self.gate.in_flight} requests in progress); nothing "
            f"was done: retry after {self.retry_after} s"
        )
        body = json.dumps(
            {"error": "overloaded", "message": message, "field": None, "detail": message}
        ).encode()
        await send(
            {
                "type": "http.response.start",
                "status": 503,
                "headers": [
                    (b"content-type", b"application/json"),
                    (b"content-length", str(len(body)).encode()),
                    (b"retry-after", self.retry_after.encode()),
                ],
            }
        )
        await send({"type": "http.response.body", "body": body})
