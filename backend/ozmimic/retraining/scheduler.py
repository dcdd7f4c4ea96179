"""When to retrain: after every E ended dialogs and/or every N minutes (APScheduler).

The scheduler runs in a background thread; the "E dialogs" trigger is a cheap count of
ended dialogs polled every few seconds (dialogs may end on any replica, so the database is
the only place that knows). Retrains themselves run through a RetrainExecutor (a child
process by default), never on the event loop.
"""

from __future__ import annotations

import logging
import threading

from apscheduler.executors.pool import ThreadPoolExecutor as JobThreads
from apscheduler.schedulers.background import BackgroundScheduler
from sqlalchemy.orm import Session, sessionmaker

from ozmimic.retraining.executor import RetrainExecutor
from ozmimic.retraining.job import RetrainJob, RetrainOutcome
from ozmimic.retraining.repository import RetrainRepository
from ozmimic.settings import Settings

log = logging.getLogger("ozmimic.retraining")


class RetrainScheduler:
    """Triggers retrains; ``outcomes`` keeps what the recent ones did (newest last)."""

    def __init__(
        self,
        settings: Settings,
        read_sessionmaker: sessionmaker[Session],
        executor: RetrainExecutor,
    ) -> None:
        self.settings = settings
        self.read_sessionmaker = read_sessionmaker
        self.executor = executor
        self.outcomes: list[RetrainOutcome] = []
        self._scheduler = BackgroundScheduler(
            executors={"default": JobThreads(4)},
            # Checks overlap a running retrain (and return at once) instead of being skipped
            # with a warning every few seconds.
            job_defaults={"coalesce": True, "max_instances": 3, "misfire_grace_time": 30},
            timezone="UTC",
        )
        # After a failed dialog-triggered retrain, wait for E more dialogs before retrying,
        # so bad data does not make the scheduler retrain in a loop.
        self._failed_at: int | None = None
        self._warmed = False
        self._lock = threading.Lock()
        self._busy = threading.Lock()

    @property
    def every_dialogs(self) -> int:
        return self.settings.retrain_every_dialogs

    def start(self) -> None:
        if self.every_dialogs > 0:
            self._scheduler.add_job(
                self.check_dialogs,
                "interval",
                seconds=self.settings.retrain_check_seconds,
                id="retrain-after-dialogs",
            )
        if self.settings.retrain_interval_minutes > 0:
            self._scheduler.add_job(
                self.run_interval,
                "interval",
                minutes=self.settings.retrain_interval_minutes,
                id="retrain-interval",
            )
        self._scheduler.start()
        log.info(
            "retrain scheduler: every %s dialogs, every %s minutes, H = %s",
            self.every_dialogs or "-",
            self.settings.retrain_interval_minutes or "-",
            self.settings.retrain_horizon,
        )

    def shutdown(self) -> None:
        self._scheduler.shutdown(wait=False)
        self.executor.shutdown()

    def _counts(self) -> tuple[int, int]:
        with self.read_sessionmaker() as session:
            repository = RetrainRepository(session)
            return repository.ended_total(), repository.last_watermark()

    def check_dialogs(self) -> RetrainOutcome | None:
        """Retrain once E dialogs have ended since the last retrain (None: not yet)."""
        if self._busy.locked():
            return None  # a retrain of this process is running; its window is being read
        ended, watermark = self._counts()
        since = max(watermark, self._failed_at or 0)
        # Start the retrain process (seconds of imports) once half of E is in, so it is
        # ready when the retrain is due, without spawning it for every short-lived server.
        if not self._warmed and ended - since >= max(1, self.every_dialogs // 2):
            self._warmed = True
            self.executor.warm()
        if ended - since < self.every_dialogs:
            return None
        outcome = self._run(
            RetrainJob(trigger=f"dialogs:{self.every_dialogs}", min_new_dialogs=self.every_dialogs)
        )
        self._failed_at = ended if outcome.status == "failed" else None
        return outcome

    def run_interval(self) -> RetrainOutcome | None:
        """The time trigger; skipped when no dialog ended since the last retrain."""
        ended, watermark = self._counts()
        if ended <= watermark:
            return None
        minutes = self.settings.retrain_interval_minutes
        return self._run(RetrainJob(trigger=f"interval:{minutes:g}min", min_new_dialogs=1))

    def _run(self, job: RetrainJob) -> RetrainOutcome:
        with self._busy:
            outcome = self.executor.run(job)
        if outcome.status == "failed":
            log.error("retrain %s failed: %s", job.trigger, outcome.reason)
        with self._lock:
            self.outcomes = [*self.outcomes[-19:], outcome]
        return outcome
