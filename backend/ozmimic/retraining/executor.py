"""Where retrains run: a niced child process (default) or a thread of this process.

A child process keeps the GIL and the CPU-heavy EM away from the event loop serving
turns, and being killed costs nothing but that retrain: nothing was written, and the
retrain lock, held here, is released. The child only prepares the candidate; this process
stores it (one short transaction, which on SQLite waits its turn at this process's writer
gate like any turn's write). The pool is recreated after a child died.
"""

from __future__ import annotations

import contextlib
import logging
import multiprocessing
import os
import threading
import time
from concurrent.futures import Future, ProcessPoolExecutor
from concurrent.futures.process import BrokenProcessPool
from typing import Any

from ozmimic.db.engine import make_engine
from ozmimic.domain import load_domain
from ozmimic.ops.metrics import observe_retrain
from ozmimic.retraining.job import Candidate, RetrainJob, RetrainOutcome, RetrainRunner
from ozmimic.settings import Settings

log = logging.getLogger("ozmimic.retraining")

CHILD_NICENESS = 19
PARENT_CHECK_SECONDS = 1.0

_child_runner: RetrainRunner | None = None


def _leave_with_parent(parent_pid: int) -> None:
    # A server killed with SIGKILL cannot shut its pool down, and the child would wait for
    # work forever (it holds its own end of the queue's pipe, so it never sees EOF).
    def watch() -> None:
        while os.getppid() == parent_pid:
            time.sleep(PARENT_CHECK_SECONDS)
        os._exit(0)

    threading.Thread(target=watch, name="ozmimic-parent-watch", daemon=True).start()


def _child_init(settings: Settings, parent_pid: int) -> None:
    """Runs once in the retrain process: lower its priority, build engine and domain."""
    global _child_runner
    _leave_with_parent(parent_pid)
    # Not permitted in some containers; the lower priority is an optimisation only. On Linux
    # SCHED_IDLE: the retrain gets a core only when no turn wants it (it still takes well
    # under its 2 s budget on a busy machine).
    with contextlib.suppress(OSError):
        os.nice(CHILD_NICENESS)
    with contextlib.suppress(OSError, AttributeError):
        os.sched_setscheduler(0, os.SCHED_IDLE, os.sched_param(0))
    # Heavy imports now, so the first retrain does not pay for them.
    import ozmimic.learning.retrain  # noqa: F401

    _child_runner = RetrainRunner(
        settings, make_engine(settings.database_url, pool_size=2), load_domain(settings.domain)
    )


def _child_prepare(job: RetrainJob) -> Candidate | RetrainOutcome:
    assert _child_runner is not None, "retrain process was not initialised"
    return _child_runner.prepare(job)


def _child_ping() -> int:
    return os.getpid()


class RetrainExecutor:
    """Runs one retrain job at a time for this process; ``run`` blocks until it is done."""

    def __init__(
        self,
        settings: Settings,
        runner: RetrainRunner,
    ) -> None:
        self.settings = settings
        self.mode = settings.retrain_executor
        self._runner = runner
        self._pool: ProcessPoolExecutor | None = None
        self._lock = threading.Lock()
        self._closed = False

    def _make_pool(self) -> ProcessPoolExecutor:
        # spawn: forking a process that runs threads (uvicorn, schedulers) is unsafe.
        return ProcessPoolExecutor(
            max_workers=1,
            mp_context=multiprocessing.get_context("spawn"),
            initializer=_child_init,
            initargs=(self.settings, os.getpid()),
        )

    def _pool_or_new(self) -> ProcessPoolExecutor:
        if self._pool is None:
            self._pool = self._make_pool()
        return self._pool

    def warm(self) -> None:
        """Start the retrain process now (imports take a second or two) without waiting."""
        if self.mode != "process" or self._closed:
            return
        with self._lock:
            future: Future[Any] = self._pool_or_new().submit(_child_ping)
        future.add_done_callback(lambda f: f.exception())

    def run(self, job: RetrainJob) -> RetrainOutcome:
        started = time.perf_counter()
        outcome = self._run(job)
        if outcome.status != "skipped":
            observe_retrain(time.perf_counter() - started, outcome.status)
        return outcome

    def _run(self, job: RetrainJob) -> RetrainOutcome:
        if self._closed:
            return RetrainOutcome("skipped", "the service is shutting down")
        runner = self._runner
        if self.mode == "thread":
            return self._guarded(lambda: runner.run(job))
        return self._guarded(lambda: runner.run(job, prepare=self._prepare_in_child))

    def _prepare_in_child(self, job: RetrainJob) -> Candidate | RetrainOutcome:
        with self._lock:
            pool = self._pool_or_new()
        try:
            return pool.submit(_child_prepare, job).result()
        except BrokenProcessPool:
            with self._lock:
                if self._pool is pool:
                    self._pool = None
            pool.shutdown(wait=False, cancel_futures=True)
            log.error("retrain %s: the retrain process died; nothing was stored", job.trigger)
            return RetrainOutcome("failed", "the retrain process died; nothing was stored")
        except Exception as error:
            log.exception("retrain %s failed", job.trigger)
            return RetrainOutcome("failed", f"retrain raised {type(error).__name__}: {error}")

    @staticmethod
    def _guarded(work: Any) -> RetrainOutcome:
        try:
            outcome: RetrainOutcome = work()
            return outcome
        except Exception as error:
            log.exception("retrain failed")
            return RetrainOutcome("failed", f"retrain raised {type(error).__name__}: {error}")

    def child_pids(self) -> list[int]:
        pool = self._pool
        processes = getattr(pool, "_processes", None) or {}
        return list(processes)

    def shutdown(self) -> None:
        self._closed = True
        with self._lock:
            pool, self._pool = self._pool, None
        if pool is not None:
            for pid in list(getattr(pool, "_processes", None) or {}):
                # A retrain in flight is abandoned: it has written nothing yet, or commits
                # atomically; waiting for it would hold up the server's shutdown.
                with contextlib.suppress(OSError):
                    os.kill(pid, 15)
            # The children are ending: joining them is quick and frees their semaphores.
            pool.shutdown(wait=True, cancel_futures=True)
