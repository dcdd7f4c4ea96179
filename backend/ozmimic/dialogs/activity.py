"""When a dialog's robot was last heard from, and the dialogs whose robot fell silent.

- `PollActivity`: a robot's next-action poll records ``dialogs.last_activity_at``, at most
  once every `POLL_TOUCH_SECONDS` per dialog and process, from one background thread, so a
  poll never waits for a write (an observation records it in its own write);
- `scan_stale`: open dialogs silent for longer than ``OZMIMIC_STALE_AFTER_SECONDS`` are
  marked (``dialogs.stale_at``, compare-and-set: once per dialog, whatever the number of
  replicas) and announced as ``dialog.stale``; `StaleDialogScanner` runs it in the
  background services.
"""

from __future__ import annotations

import logging
import threading
import time
from concurrent.futures import ThreadPoolExecutor
from datetime import timedelta

from ozmimic.db.base import utcnow
from ozmimic.dialogs.repository import DialogRepository, StaleDialog
from ozmimic.dialogs.runtime import DialogsRuntime

log = logging.getLogger("ozmimic")

POLL_TOUCH_SECONDS = 5.0
STALE_EVENT = "dialog.stale"


class PollActivity:
    """Records robots' polls as activity, throttled per dialog."""

    def __init__(self, every_seconds: float = POLL_TOUCH_SECONDS) -> None:
        self.every_seconds = every_seconds
        # By database and dialog: one process may serve several apps (tests do).
        self._touched: dict[tuple[str, int], float] = {}
        self._lock = threading.Lock()
        self._writer = ThreadPoolExecutor(max_workers=1, thread_name_prefix="ozmimic-activity")

    def heard(self, runtime: DialogsRuntime, dialog_id: int) -> None:
        now = time.monotonic()
        key = (runtime.settings.database_url, dialog_id)
        with self._lock:
            if now - self._touched.get(key, -self.every_seconds) < self.every_seconds:
                return
            self._touched[key] = now
            if len(self._touched) > 10_000:  # forget dialogs long gone
                cutoff = now - 10 * self.every_seconds
                self._touched = {k: v for k, v in self._touched.items() if v > cutoff}

        def touch() -> None:
            try:
                with runtime.sessionmaker.begin() as session:
                    DialogRepository(session).touch_activity(dialog_id, utcnow())
            except Exception:
                log.warning("could not record the activity of dialog %s", dialog_id, exc_info=True)

        self._writer.submit(touch)


POLL_ACTIVITY = PollActivity()


def scan_stale(runtime: DialogsRuntime) -> list[StaleDialog]:
    """Mark and announce the dialogs that fell silent since the last scan (one transaction)."""
    after = runtime.settings.stale_after_seconds
    if after <= 0:
        return []
    now = utcnow()
    with runtime.sessionmaker.begin() as session:
        marked = DialogRepository(session).mark_stale(now - timedelta(seconds=after), now)
    for dialog in marked:  # committed: announce
        silent = (now - dialog.last_activity_at).total_seconds()
        runtime.bus.publish(
            STALE_EVENT,
            dialog.id,
            dialog.current_turn,
            dialog.robot,
            last_activity_at=dialog.last_activity_at.isoformat(),
            silent_seconds=round(silent, 1),
        )
    return marked


def scan_interval(stale_after_seconds: float) -> float:
    """A quarter of the stale time, between 0.5 s and 30 s."""
    return min(30.0, max(0.5, stale_after_seconds / 4))


class StaleDialogScanner:
    """A daemon thread running `scan_stale` every `scan_interval`."""

    def __init__(self, runtime: DialogsRuntime) -> None:
        self.runtime = runtime
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None

    def start(self) -> StaleDialogScanner:
        if self.runtime.settings.stale_after_seconds > 0:
            self._thread = threading.Thread(target=self._loop, name="ozmimic-stale", daemon=True)
            self._thread.start()
        return self

    def _loop(self) -> None:
        interval = scan_interval(self.runtime.settings.stale_after_seconds)
        while not self._stop.wait(interval):
            try:
                scan_stale(self.runtime)
            except Exception:
                log.warning("the stale dialog scan failed", exc_info=True)

    def stop(self) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=5)
