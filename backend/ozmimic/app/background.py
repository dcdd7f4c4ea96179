"""What a serve process runs beside HTTP, and what `ozmimic worker` runs instead of it.

- PostgreSQL only: the LISTEN/NOTIFY relay, so SSE clients of every replica get all events;
- the active-model watcher (switch to a new version within a second, announce it);
- SQLite only: WAL checkpoints, off the requests' commits;
- unless disabled (`serve --no-scheduler`): the retrain scheduler;
- serving processes only: the supervised deadline worker (proposals commit at their
  stored deadline). Not in `ozmimic worker`: it relays no events, so a commit there would
  reach the consoles and the robots' long-polls only by their once-a-second re-check.
- the stale-dialog scan (`dialogs.activity`): robots silent too long, announced once.
"""

from __future__ import annotations

import logging
import threading

from ozmimic.app.runtime import Runtime
from ozmimic.bus.events import LiveEvent
from ozmimic.bus.relay import PostgresEventRelay
from ozmimic.db.checkpoint import WalCheckpointer
from ozmimic.db.engine import is_sqlite
from ozmimic.dialogs.activity import StaleDialogScanner
from ozmimic.dialogs.deadlines import DeadlineWorker
from ozmimic.registry.watcher import ActiveModelWatcher
from ozmimic.retraining import RetrainExecutor, RetrainRunner, RetrainScheduler

log = logging.getLogger("ozmimic")

WAKING_EVENTS = frozenset({"decision", "dialog.ended", "observation"})


def build_executor(runtime: Runtime) -> RetrainExecutor:
    models, sessions = runtime.models, runtime.read_sessionmaker
    runner = RetrainRunner(
        runtime.settings,
        runtime.engine,
        runtime.domain,
        on_activated=lambda: models.reload(sessions),
    )
    return RetrainExecutor(runtime.settings, runner)


class BackgroundServices:
    """Started in the app's lifespan (or by the worker), stopped in reverse order."""

    def __init__(self, runtime: Runtime, *, scheduler: bool, relay: bool = True) -> None:
        self.runtime = runtime
        self.relay: PostgresEventRelay | None = None
        self.watcher: ActiveModelWatcher | None = None
        self.scheduler: RetrainScheduler | None = None
        self.checkpointer: WalCheckpointer | None = None
        self.deadlines: DeadlineWorker | None = None
        self.stale_scanner: StaleDialogScanner | None = None
        # Also serves API/CLI-requested retrains; its retrain process starts on first use.
        self.executor = build_executor(runtime)
        self._want_scheduler = scheduler
        self._want_relay = relay

    def start(self) -> BackgroundServices:
        runtime, settings = self.runtime, self.runtime.settings
        if is_sqlite(runtime.engine):
            self.checkpointer = WalCheckpointer(runtime.engine).start()
        if self._want_relay:
            # A serving process: revocations by the others must reach its bearer cache.
            runtime.revocations.start()
        if self._want_relay and runtime.engine.dialect.name == "postgresql":
            self.relay = PostgresEventRelay(
                settings.database_url, runtime.bus, on_remote=self._wake_waiters
            )
            self.relay.start()
        self.watcher = ActiveModelWatcher(
            runtime.read_sessionmaker,
            runtime.models,
            runtime.bus,
            settings.active_model_poll_seconds,
        )
        self.watcher.start()
        if self._want_relay:
            # Serving processes only: the event reaches consoles through this process's bus.
            self.stale_scanner = StaleDialogScanner(runtime).start()
        if self._want_scheduler:
            self.scheduler = RetrainScheduler(settings, runtime.read_sessionmaker, self.executor)
            self.scheduler.start()
        if self._want_relay:
            self.deadlines = DeadlineWorker(runtime).start()
        return self

    def _wake_waiters(self, event: LiveEvent) -> None:
        # A robot long-polling here for an act the wizard decided on another replica.
        if event.dialog_id is not None and event.type in WAKING_EVENTS:
            self.runtime.waiters.notify(event.dialog_id)

    def stop(self) -> None:
        if self.deadlines is not None:
            self.deadlines.stop()
        if self.stale_scanner is not None:
            self.stale_scanner.stop()
        if self.scheduler is not None:
            self.scheduler.shutdown()
        self.executor.shutdown()
        if self.watcher is not None:
            self.watcher.stop()
        if self.relay is not None:
            self.relay.stop()
        if self._want_relay:
            self.runtime.revocations.stop()
        if self.checkpointer is not None:
            self.checkpointer.stop()


def run_worker(runtime: Runtime, stop: threading.Event) -> None:
    """The retrain scheduler alone (no HTTP) until ``stop`` is set; supervised deadlines
    are the serving processes' (they relay the commit's events)."""
    services = BackgroundServices(runtime, scheduler=True, relay=False).start()
    log.info("ozmimic worker running (retrain scheduler only)")
    try:
        stop.wait()
    finally:
        services.stop()
