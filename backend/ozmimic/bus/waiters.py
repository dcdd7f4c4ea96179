"""Long-poll wake-ups: a robot waiting for turn t's act sleeps on a future, not a loop."""

from __future__ import annotations

import asyncio
import threading
from collections import defaultdict
from typing import Any


class ShuttingDown:
    """What a waiter is woken with when the server stops: answer now, do not wait on."""


SHUTTING_DOWN = ShuttingDown()


class DialogWaiters:
    """Futures per dialog, resolved (thread-safely) when something about the dialog changes."""

    def __init__(self) -> None:
        self._waiters: dict[int, set[asyncio.Future[Any]]] = defaultdict(set)
        self._lock = threading.Lock()
        self._loop: asyncio.AbstractEventLoop | None = None
        self._closed = False

    def bind(self, loop: asyncio.AbstractEventLoop) -> None:
        self._loop = loop

    def register(self, dialog_id: int) -> asyncio.Future[Any]:
        """Register before checking the database so a change in between is not missed."""
        future: asyncio.Future[Any] = asyncio.get_running_loop().create_future()
        with self._lock:
            if self._closed:
                future.set_result(SHUTTING_DOWN)
            else:
                self._waiters[dialog_id].add(future)
        return future

    def close(self) -> None:
        """The server is stopping: wake every waiter (and every later one) with
        `SHUTTING_DOWN`, so parked long-polls answer at once instead of holding the
        shutdown for their whole wait. Call on the event loop."""
        with self._lock:
            self._closed = True
            futures = [f for waiting in self._waiters.values() for f in waiting]
            self._waiters.clear()
        _resolve_all(futures, SHUTTING_DOWN)

    def unregister(self, dialog_id: int, future: asyncio.Future[Any]) -> None:
        with self._lock:
            waiters = self._waiters.get(dialog_id)
            if waiters is not None:
                waiters.discard(future)
                if not waiters:
                    del self._waiters[dialog_id]

    def notify(self, dialog_id: int, value: Any = None) -> None:
        """Callable from any thread; `value` (e.g. the decided act) is handed to the waiters."""
        with self._lock:
            futures = list(self._waiters.pop(dialog_id, ()))
        loop = self._loop
        if not futures or loop is None or loop.is_closed():
            return
        loop.call_soon_threadsafe(_resolve_all, futures, value)


def _resolve_all(futures: list[asyncio.Future[Any]], value: Any) -> None:
    for future in futures:
        if not future.done():
            future.set_result(value)
