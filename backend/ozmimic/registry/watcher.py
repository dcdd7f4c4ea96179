"""Every replica switches to a newly activated version within a second.

Turns already read the active id on every request; this thread also polls it twice a
second so that the new version is loaded before the next turn needs it, and so that the
consoles of this replica hear ``model.activated`` whoever activated it (another replica,
the CLI, the retrain worker) — exactly once per change.
"""

from __future__ import annotations

import logging
import threading

from sqlalchemy.orm import Session, sessionmaker

from ozmimic.bus.events import EventBus, LiveEvent
from ozmimic.registry.cache import ActiveModelCache
from ozmimic.registry.repository import ModelVersionRepository

log = logging.getLogger("ozmimic.models")


class ActiveModelWatcher:
    """Polls the active-version pointer; preloads and announces changes."""

    def __init__(
        self,
        read_sessionmaker: sessionmaker[Session],
        models: ActiveModelCache,
        bus: EventBus,
        interval_seconds: float = 0.5,
    ) -> None:
        self.read_sessionmaker = read_sessionmaker
        self.models = models
        self.bus = bus
        self.interval = interval_seconds
        self._announced: int | None = None
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None

    def start(self) -> None:
        # Loading a trained version needs scikit-learn; importing it takes seconds, which the
        # first switch (and the turns waiting on it) would otherwise pay.
        import ozmimic.policy  # noqa: F401

        self._announced = self._active_id()
        self.bus.add_forwarder(self._saw)
        self._thread = threading.Thread(target=self._loop, name="ozmimic-active-model", daemon=True)
        self._thread.start()

    def stop(self) -> None:
        self.bus.remove_forwarder(self._saw)
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=3.0)

    def _saw(self, event: LiveEvent) -> None:
        # This process announced it already (activation through its own API).
        if event.type == "model.activated":
            with self._lock:
                self._announced = event.payload.get("version_id")

    def _active_id(self) -> int | None:
        with self.read_sessionmaker() as session:
            return ModelVersionRepository(session).active_id()

    def check(self) -> int | None:
        """One poll: returns the active id (and announces it if it changed)."""
        with self.read_sessionmaker() as session:
            active = ModelVersionRepository(session).active_id()
            if active is None:
                return None
            current = self.models.peek()
            if current is None or current.version_id != active:
                self.models.get(session)
        with self._lock:
            previous = self._announced
            if active == previous:
                return active
            self._announced = active
        log.info("model version %s is active (was %s)", active, previous)
        self.bus.publish("model.activated", version_id=active, previous=previous)
        return active

    def _loop(self) -> None:
        while not self._stop.wait(self.interval):
            try:
                self.check()
            except Exception:  # a database hiccup must not end the thread
                log.exception("active model watcher: poll failed")
