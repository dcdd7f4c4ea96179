"""Live events across replicas: PostgreSQL LISTEN/NOTIFY.

Every event published on this process's bus is sent with ``pg_notify`` by a sender thread
(requests never wait for it); a listener thread injects the other replicas' events into the
local bus, so an SSE client of any replica sees the events of all of them.
``model.activated`` is not relayed: each replica's ActiveModelWatcher announces activations
itself, whoever made them (API, CLI, the retrain worker).
"""

from __future__ import annotations

import json
import logging
import os
import queue
import threading
import time
from collections.abc import Callable
from typing import Any

import psycopg

from ozmimic.bus.events import EventBus, LiveEvent
from ozmimic.db.engine import psycopg_conninfo

log = logging.getLogger("ozmimic.events")

CHANNEL = "ozmimic_events"
# NOTIFY payloads are limited to 8000 bytes; larger events travel without their payload.
MAX_PAYLOAD_BYTES = 7800
NOT_RELAYED = frozenset({"model.activated"})


def encode(event: LiveEvent, origin: str) -> str:
    message: dict[str, Any] = {"origin": origin, **event.to_json()}
    text = json.dumps(message, separators=(",", ":"))
    if len(text.encode()) > MAX_PAYLOAD_BYTES:
        message["payload"] = {"truncated": True}
        text = json.dumps(message, separators=(",", ":"))
    return text


def decode(text: str) -> tuple[str, LiveEvent]:
    data = json.loads(text)
    event = LiveEvent(
        id=str(data["id"]),
        type=str(data["type"]),
        dialog_id=data.get("dialog_id"),
        turn=data.get("turn"),
        robot=data.get("robot"),
        payload=dict(data.get("payload") or {}),
        at=float(data.get("at") or time.time()),
    )
    return str(data.get("origin")), event


class PostgresEventRelay:
    """Forwards this bus's events to the other replicas and theirs to this bus."""

    def __init__(
        self,
        database_url: str,
        bus: EventBus,
        on_remote: Callable[[LiveEvent], None] | None = None,
    ) -> None:
        self.conninfo = psycopg_conninfo(database_url)
        self.bus = bus
        # E.g. wake this replica's long-polls when another replica stored a decision.
        self.on_remote = on_remote
        self.origin = f"{bus.boot}:{os.getpid()}:{id(bus):x}"
        self._outbox: queue.Queue[str | None] = queue.Queue(maxsize=100_000)
        self._stop = threading.Event()
        self._listening = threading.Event()
        self._threads: list[threading.Thread] = []

    def start(self, timeout: float = 5.0) -> None:
        self.bus.add_forwarder(self._enqueue)
        for target, name in ((self._send_loop, "sender"), (self._listen_loop, "listener")):
            thread = threading.Thread(target=target, name=f"ozmimic-relay-{name}", daemon=True)
            thread.start()
            self._threads.append(thread)
        # Events published before LISTEN took effect would be missed by the other side only
        # in its first moments; waiting here keeps start-up deterministic.
        self._listening.wait(timeout)

    def stop(self) -> None:
        self.bus.remove_forwarder(self._enqueue)
        self._stop.set()
        self._outbox.put(None)
        for thread in self._threads:
            thread.join(timeout=3.0)

    def _enqueue(self, event: LiveEvent) -> None:
        if event.type in NOT_RELAYED:
            return
        try:
            self._outbox.put_nowait(encode(event, self.origin))
        except queue.Full:
            log.warning("event relay outbox full; dropped %s", event.type)

    def _send_loop(self) -> None:
        connection: psycopg.Connection[Any] | None = None
        pending: str | None = None
        while not self._stop.is_set():
            if pending is None:
                pending = self._outbox.get()
                if pending is None:
                    break
            try:
                if connection is None or connection.closed:
                    connection = psycopg.connect(self.conninfo, autocommit=True)
                connection.execute("SELECT pg_notify(%s, %s)", (CHANNEL, pending))
                pending = None
            except psycopg.Error as error:
                log.warning("event relay: NOTIFY failed (%s); retrying", error)
                connection = None
                self._stop.wait(0.5)
        if connection is not None:
            connection.close()

    def _listen_loop(self) -> None:
        while not self._stop.is_set():
            try:
                with psycopg.connect(self.conninfo, autocommit=True) as connection:
                    connection.execute(f"LISTEN {CHANNEL}")
                    self._listening.set()
                    while not self._stop.is_set():
                        for notify in connection.notifies(timeout=0.25):
                            self._receive(notify.payload)
            except psycopg.Error as error:
                if self._stop.is_set():
                    break
                log.warning("event relay: LISTEN connection lost (%s); reconnecting", error)
                self._stop.wait(0.5)

    def _receive(self, payload: str) -> None:
        try:
            origin, event = decode(payload)
        except (ValueError, KeyError, TypeError):
            log.warning("event relay: ignored a malformed notification")
            return
        if origin == self.origin:
            return
        self.bus.inject(event)
        if self.on_remote is not None:
            self.on_remote(event)
