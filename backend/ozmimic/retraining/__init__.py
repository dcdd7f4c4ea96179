"""Lifelong learning in the service: scheduled retrains, the activation gate, the lock.

runner = RetrainRunner(settings, engine, domain)
outcome = runner.run(RetrainJob(trigger="cli"))        # in this thread
executor = RetrainExecutor(settings, runner)            # or in a niced child process
scheduler = RetrainScheduler(settings, read_sessionmaker, executor); scheduler.start()
"""

from ozmimic.retraining.executor import RetrainExecutor
from ozmimic.retraining.gate import GateDecision
from ozmimic.retraining.job import RetrainJob, RetrainOutcome, RetrainRunner
from ozmimic.retraining.lock import RetrainLock
from ozmimic.retraining.scheduler import RetrainScheduler

__all__ = [
    "GateDecision",
    "RetrainExecutor",
    "RetrainJob",
    "RetrainLock",
    "RetrainOutcome",
    "RetrainRunner",
    "RetrainScheduler",
]
