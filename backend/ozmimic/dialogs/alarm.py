"""The bell a stored supervised deadline rings: it wakes the deadline worker at once."""

from __future__ import annotations

import threading
from datetime import datetime


class DeadlineAlarm:
    """Wakes the worker when a proposal with a deadline was stored by this process."""

    def __init__(self) -> None:
        self._event = threading.Event()

    def ring(self, deadline: datetime | None = None) -> None:
        self._event.set()

    def wait(self, seconds: float) -> bool:
        rang = self._event.wait(max(0.0, seconds))
        self._event.clear()
        return rang
