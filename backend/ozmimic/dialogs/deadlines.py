"""Supervised mode's clock: proposals commit at their stored deadline, on the server.

The deadline is a column of the turn (``turns.proposal_deadline``), so the clock survives
a restart and needs no open console. `DeadlineWorker` (a thread of every serving process,
and of ``ozmimic worker``) asks the database for the earliest running deadline, sleeps
until it (or until `DeadlineAlarm.ring`, in `dialogs.alarm`, says a nearer one was stored),
and commits what is due. The commit is a compare-and-set on the turn (act IS NULL, not
held, deadline passed): with several replicas one of them wins, the others write nothing.
"""

from __future__ import annotations

import logging
import threading
from datetime import datetime

from ozmimic.db.base import utcnow
from ozmimic.dialogs.repository import DialogRepository
from ozmimic.dialogs.runtime import DialogsRuntime
from ozmimic.dialogs.service import commit_due_proposals

log = logging.getLogger("ozmimic.deadlines")

# Another replica may store a proposal this process hears nothing of: look again this often.
RESCAN_SECONDS = 1.0
# A failed scan (the database away) is retried after this long.
RETRY_SECONDS = 0.5
DUE_BATCH = 100


class DeadlineWorker:
    """One thread: sleep until the next stored deadline, commit what is due, repeat."""

    def __init__(self, runtime: DialogsRuntime, rescan_seconds: float = RESCAN_SECONDS) -> None:
        self.runtime = runtime
        self.rescan_seconds = rescan_seconds
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self.committed = 0

    def start(self) -> DeadlineWorker:
        self._thread = threading.Thread(target=self._run, name="ozmimic-deadlines", daemon=True)
        self._thread.start()
        return self

    def stop(self) -> None:
        self._stop.set()
        self.runtime.deadline_alarm.ring()
        if self._thread is not None:
            self._thread.join(5)
            self._thread = None

    def _run(self) -> None:
        while not self._stop.is_set():
            try:
                pause = self.run_once()
            except Exception:  # the database away, a broken row: log, retry shortly
                log.exception("deadline scan failed")
                pause = RETRY_SECONDS
            if self._stop.is_set():
                return
            self.runtime.deadline_alarm.wait(pause)

    def run_once(self) -> float:
        """Commit every due proposal; the seconds to sleep until the next deadline."""
        self.committed += commit_due_proposals(self.runtime, DUE_BATCH)
        upcoming = self._next_deadline()
        if upcoming is None:
            return self.rescan_seconds
        wait = (upcoming - utcnow()).total_seconds()
        if wait <= 0:
            return 0.0
        return min(wait, self.rescan_seconds)

    def _next_deadline(self) -> datetime | None:
        with self.runtime.read_sessionmaker() as session:
            return DialogRepository(session).next_deadline()
