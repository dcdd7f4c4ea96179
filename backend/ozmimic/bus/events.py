"""In-process publish/subscribe of live events, with a replay buffer for ``Last-Event-ID``.

Events are published from worker threads (after a commit) and consumed by asyncio tasks
(SSE streams), so delivery hops onto the event loop with ``call_soon_threadsafe``.
"""

from __future__ import annotations

import asyncio
import itertools
import threading
import time
from collections import deque
from collections.abc import AsyncIterator, Callable
from dataclasses import dataclass, field
from typing import Any

EVENT_TYPES = (
    "dialog.opened",
    "observation",
    "suggestion",
    "proposal",
    "mode",
    "decision",
    "label",
    "dialog.ended",
    "dialog.stale",
    "model.activated",
)


@dataclass(frozen=True)
class LiveEvent:
    """One event: ``id`` is ``<boot>-<sequence>`` so ids stay unique across restarts."""

    id: str
    type: str
    dialog_id: int | None
    turn: int | None
    robot: str | None
    payload: dict[str, Any]
    at: float = field(default_factory=time.time)

    def to_json(self) -> dict[str, Any]:
        return {
            "id": self.id,
            "type": self.type,
            "dialog_id": self.dialog_id,
            "turn": self.turn,
            "robot": self.robot,
            "at": self.at,
            "payload": self.payload,
        }


@dataclass(eq=False)  # identity hash: subscribers live in a set
class _Subscriber:
    queue: asyncio.Queue[LiveEvent]
    dialog_id: int | None
    robot: str | None

    def wants(self, event: LiveEvent) -> bool:
        if self.dialog_id is not None and event.dialog_id != self.dialog_id:
            return False
        return self.robot is None or event.robot == self.robot


class EventBus:
    """Fan-out of events to SSE subscribers of this process."""

    def __init__(self, buffer_size: int = 2000) -> None:
        self.boot = f"{int(time.time() * 1000):x}"
        self._sequence = itertools.count(1)
        self._buffer: deque[LiveEvent] = deque(maxlen=buffer_size)
        self._subscribers: set[_Subscriber] = set()
        self._lock = threading.Lock()
        self._loop: asyncio.AbstractEventLoop | None = None
        # Called with every event published here (not with injected ones): the PostgreSQL
        # relay forwards them to the other replicas.
        self._forwarders: list[Callable[[LiveEvent], None]] = []

    def add_forwarder(self, forward: Callable[[LiveEvent], None]) -> None:
        self._forwarders.append(forward)

    def remove_forwarder(self, forward: Callable[[LiveEvent], None]) -> None:
        if forward in self._forwarders:
            self._forwarders.remove(forward)

    def bind(self, loop: asyncio.AbstractEventLoop) -> None:
        self._loop = loop

    def publish(
        self,
        type: str,
        dialog_id: int | None = None,
        turn: int | None = None,
        robot: str | None = None,
        **payload: Any,
    ) -> LiveEvent:
        with self._lock:
            event = LiveEvent(
                f"{self.boot}-{next(self._sequence)}", type, dialog_id, turn, robot, payload
            )
            targets = self._buffer_locked(event)
        self._deliver(event, targets)
        for forward in list(self._forwarders):
            forward(event)
        return event

    def inject(self, event: LiveEvent) -> None:
        """Deliver an event published by another process (kept with its own id)."""
        with self._lock:
            targets = self._buffer_locked(event)
        self._deliver(event, targets)

    def _buffer_locked(self, event: LiveEvent) -> list[_Subscriber]:
        self._buffer.append(event)
        return [s for s in self._subscribers if s.wants(event)]

    def _deliver(self, event: LiveEvent, targets: list[_Subscriber]) -> None:
        loop = self._loop
        if loop is not None and not loop.is_closed():
            for subscriber in targets:
                loop.call_soon_threadsafe(subscriber.queue.put_nowait, event)

    def _replay(self, last_event_id: str | None, subscriber: _Subscriber) -> list[LiveEvent]:
        if not last_event_id:
            return []
        # The buffer also holds other replicas' events (in arrival order), so resume after
        # the position of the id when it is there; a client behind a round-robin proxy
        # may reconnect to a different replica than the one that sent the id.
        ids = [e.id for e in self._buffer]
        if last_event_id in ids:
            position = ids.index(last_event_id)
            return [e for e in list(self._buffer)[position + 1 :] if subscriber.wants(e)]
        boot, _, seq = last_event_id.partition("-")
        after = int(seq) if boot == self.boot and seq.isdigit() else 0
        return [
            e for e in self._buffer if int(e.id.rpartition("-")[2]) > after and subscriber.wants(e)
        ]

    async def subscribe(
        self,
        dialog_id: int | None = None,
        robot: str | None = None,
        last_event_id: str | None = None,
    ) -> AsyncIterator[LiveEvent]:
        subscriber = _Subscriber(asyncio.Queue(maxsize=10_000), dialog_id, robot)
        with self._lock:
            backlog = self._replay(last_event_id, subscriber)
            self._subscribers.add(subscriber)
        try:
            for event in backlog:
                yield event
            while True:
                yield await subscriber.queue.get()
        finally:
            with self._lock:
                self._subscribers.discard(subscriber)

    @property
    def subscriber_count(self) -> int:
        return len(self._subscribers)
