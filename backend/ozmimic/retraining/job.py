"""One retrain of the lifelong loop, from reading the window to storing the version.

    lock → prepare: read the last H ended dialogs → θ by EM (from θ_0) → policy on the
    training dialogs → held-out gate against the active version → store: one short write
    transaction.

Nothing is written before the last step, and that step is a single transaction: a retrain
that raises or is killed leaves the active version serving and no half-written version.
Stored turns are only read, so dialogs still open are untouched. ``prepare`` hands over a
``Candidate`` of plain data, so a retrain process can prepare while the serving process
stores: on SQLite its write then queues on the serving process's own writer gate instead of
holding the database lock from a low-priority process, which would make every turn sleep
in SQLite's busy handler until it let go.
"""

from __future__ import annotations

import logging
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any, Literal

from sqlalchemy import Engine
from sqlalchemy.orm import Session, sessionmaker

from ozmimic.auth.repository import AuditRepository
from ozmimic.db.engine import make_sessionmaker
from ozmimic.db.session import on_commit
from ozmimic.domain import Domain
from ozmimic.orm import ModelVersion
from ozmimic.registry.repository import ModelVersionRepository
from ozmimic.retraining.gate import GateDecision, choose_theta, decide, held_out_calibration
from ozmimic.retraining.lock import RetrainLock
from ozmimic.retraining.repository import RetrainRepository
from ozmimic.retraining.window import Window, build_window
from ozmimic.settings import Settings

log = logging.getLogger("ozmimic.retraining")

Status = Literal["activated", "stored", "skipped", "failed"]


@dataclass(frozen=True)
class RetrainJob:
    """What to retrain and why. ``min_new_dialogs`` is re-checked under the lock, so of
    several schedulers that saw the same E new dialogs only the first one retrains."""

    trigger: str
    actor: str = "scheduler"
    horizon: int | None = None
    learn_model: bool = True
    activate: bool = True
    min_new_dialogs: int = 0


@dataclass(frozen=True)
class RetrainOutcome:
    """What a retrain did; ``version_id`` is set when a version was stored."""

    status: Status
    reason: str
    version_id: int | None = None
    seconds: float = 0.0
    n_dialogs: int = 0
    metrics: dict[str, Any] = field(default_factory=dict)


def beta_for(settings: Settings, iteration: int, window_dialogs: int, horizon: int) -> float:
    """β_{i+1} for the dagger dialogs served by the version of retrain i (Algorithm 1)."""
    from ozmimic.learning.lifelong import BetaSchedule

    schedule = BetaSchedule(settings.beta_schedule, settings.beta_initial, settings.beta_decay)
    return float(schedule.value(iteration + 1, window_dialogs, horizon))


def json_safe(value: Any) -> Any:
    if isinstance(value, dict):
        return {str(k): json_safe(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [json_safe(v) for v in value]
    if hasattr(value, "item"):
        return value.item()
    if isinstance(value, float) and value != value:  # NaN is not JSON
        return None
    return value


@dataclass(frozen=True)
class Candidate:
    """A retrained version ready to store (plain data: it crosses process boundaries)."""

    active_id: int
    base_id: int
    data_window: list[int]
    ended_total: int
    iteration: int
    theta: dict[str, Any]
    policy: dict[str, Any]
    metrics: dict[str, Any]
    timings: dict[str, float]
    gate: GateDecision
    prepare_seconds: float


@dataclass
class _Read:
    active_id: int
    active_theta: dict[str, Any]
    active_policy: dict[str, Any] | None
    base_id: int
    base_theta: dict[str, Any]
    window: Window
    ended_total: int
    iteration: int


class RetrainRunner:
    """Runs retrain jobs against one database (in this process or a retrain process)."""

    def __init__(
        self,
        settings: Settings,
        engine: Engine,
        domain: Domain,
        on_activated: Callable[[], None] | None = None,
    ) -> None:
        self.settings = settings
        self.engine = engine
        self.domain = domain
        # Told the moment a version stored here is committed as active (the serving
        # process's model cache then reads the pointer again on its next turn).
        self.on_activated = on_activated
        self.sessionmaker: sessionmaker[Session] = make_sessionmaker(engine)
        self.read_sessionmaker: sessionmaker[Session] = make_sessionmaker(engine, readonly=True)

    def run(
        self,
        job: RetrainJob,
        prepare: Callable[[RetrainJob], Candidate | RetrainOutcome] | None = None,
    ) -> RetrainOutcome:
        """The whole retrain under the retrain lock, stored from this process; ``prepare``
        (default ``self.prepare``) may compute the candidate elsewhere (a retrain process)."""
        lock = RetrainLock(self.engine)
        if not lock.acquire():
            return RetrainOutcome("skipped", "another retrain is running")
        try:
            prepared = (prepare or self.prepare)(job)
            return prepared if isinstance(prepared, RetrainOutcome) else self.store(job, prepared)
        finally:
            lock.release()

    def prepare(self, job: RetrainJob) -> Candidate | RetrainOutcome:
        """Everything but the write; the caller holds the retrain lock.

        Returns the outcome instead when there is nothing to store (skipped or failed).
        """
        started = time.perf_counter()
        from ozmimic.belief import DialogModel
        from ozmimic.learning.config import SERVICE_LEARNING
        from ozmimic.learning.retrain import NotEnoughDataError, RetrainConfig, learn_model, retrain
        from ozmimic.policy import ImitationPolicy

        horizon = job.horizon or self.settings.retrain_horizon
        data = self._read(horizon)
        if job.min_new_dialogs:
            with self.read_sessionmaker() as session:
                watermark = RetrainRepository(session).last_watermark()
            if data.ended_total - watermark < job.min_new_dialogs:
                return RetrainOutcome(
                    "skipped",
                    f"only {data.ended_total - watermark} new ended dialogs since the last "
                    f"retrain (E = {job.min_new_dialogs})",
                )
        read_done = time.perf_counter()
        window = data.window
        if not len(window):
            return RetrainOutcome("failed", "no ended dialog with observed turns to learn from")
        train, held_out = window.split(self.settings.retrain_holdout_every)
        if train.labeled_turns() == 0 and held_out.labeled_turns() > 0:
            # A tiny window that is all held out: train on it and compare on nothing.
            train, held_out = window, Window([], [])
        if train.labeled_turns() == 0:
            return RetrainOutcome(
                "failed",
                f"not enough labeled turns to train a policy: none in the {len(train)} "
                "training dialogs of the window",
                n_dialogs=len(window),
            )
        base = DialogModel.from_dict(data.base_theta, self.domain)
        active_model = DialogModel.from_dict(data.active_theta, self.domain)
        learning = SERVICE_LEARNING
        em_metrics: dict[str, Any] = {}
        learned = None
        if job.learn_model and learning.learn_model and len(window.people()):
            # EM uses no labels, so the held-out dialogs may inform θ; only the classifier
            # must not see them. Teaching dialogs are θ's own samples: left out.
            learned, em_metrics = learn_model(
                window.people().dialogs, base, RetrainConfig.from_learning(learning)
            )
        em_done = time.perf_counter()
        try:
            # The labels keep the φ their wizards saw; where a turn has none (imported
            # dialogs), φ is rebuilt under the θ the wizards see now.
            result = retrain(
                train.dialogs,
                active_model,
                RetrainConfig.from_learning(learning, learn_model=False),
            )
        except NotEnoughDataError as error:
            return RetrainOutcome(
                "failed",
                f"not enough labeled turns to train a policy: {error}",
                n_dialogs=len(window),
            )
        fit_done = time.perf_counter()
        theta = choose_theta(result.policy, active_model, learned, held_out.dialogs)
        if theta.chosen == "em":
            assert learned is not None
            result.model = learned
        active_policy = (
            ImitationPolicy.from_dict(data.active_policy) if data.active_policy else None
        )
        gate = decide(
            result,
            active_policy,
            active_model,
            data.active_id,
            held_out.dialogs,
            held_out.labeled_turns(),
            self.settings.regression_tolerance,
        )
        evaluate_done = time.perf_counter()
        timings = {
            "read_seconds": read_done - started,
            "em_seconds": em_done - read_done,
            "features_seconds": result.metrics["timings"]["features_seconds"],
            "fit_seconds": result.metrics["timings"]["fit_seconds"],
            "policy_seconds": fit_done - em_done,
            "evaluate_seconds": evaluate_done - fit_done,
        }
        metrics = {
            **{k: v for k, v in result.metrics.items() if k != "timings"},
            **em_metrics,
            "n_dialogs": len(window),
            "n_train_dialogs": len(train),
            "n_held_out_dialogs": len(held_out),
            "n_teaching_dialogs": sum(window.teaching),
            "train_dialog_ids": list(train.dialog_ids),
            "held_out_dialog_ids": list(held_out.dialog_ids),
            "theta_choice": theta.to_dict(),
            "held_out_accuracy": gate.candidate_accuracy,
            "active_held_out_accuracy": gate.active_accuracy,
            "held_out_calibration": held_out_calibration(
                result.policy, result.model, held_out.dialogs
            ),
        }
        return Candidate(
            active_id=data.active_id,
            base_id=data.base_id,
            data_window=list(data.window.dialog_ids),
            ended_total=data.ended_total,
            iteration=data.iteration,
            theta=result.model.to_dict(),
            policy=result.policy.to_dict(),
            metrics=json_safe(metrics),
            timings=timings,
            gate=gate,
            prepare_seconds=time.perf_counter() - started,
        )

    def _read(self, horizon: int) -> _Read:
        with self.read_sessionmaker() as session:
            versions = ModelVersionRepository(session)
            active_id = versions.active_id()
            if active_id is None:
                raise RuntimeError("no active model version (the database is not seeded)")
            active = versions.get(active_id)
            assert active is not None
            repository = RetrainRepository(session)
            base = repository.base_version() or active
            dialogs = repository.window(horizon)
            turns = repository.observed_turns([d.id for d in dialogs])
            return _Read(
                active_id=active_id,
                active_theta=active.theta,
                active_policy=active.policy,
                base_id=base.id,
                base_theta=base.theta,
                window=build_window(dialogs, turns),
                ended_total=repository.ended_total(),
                iteration=repository.retrain_count() + 1,
            )

    def store(self, job: RetrainJob, candidate: Candidate) -> RetrainOutcome:
        """Store ``candidate`` as a version, activated if the gate accepted it, in one
        transaction; the caller holds the retrain lock."""
        horizon = job.horizon or self.settings.retrain_horizon
        timings = dict(candidate.timings)
        n_dialogs = len(candidate.data_window)
        write_started = time.perf_counter()
        with self.sessionmaker.begin() as session:
            versions = ModelVersionRepository(session)
            audit = AuditRepository(session)
            current = versions.active_id()
            gate_record = candidate.gate.to_dict()
            activate = job.activate and candidate.gate.accepted
            if activate and current != candidate.active_id:
                # Someone activated (or rolled back to) another version meanwhile: their
                # choice stands; this candidate was compared with a version no longer active.
                activate = False
                gate_record["reason"] += (
                    f"; not activated: version {current} was activated during the retrain"
                )
            elif candidate.gate.accepted and not job.activate:
                gate_record["reason"] += "; not activated: stored only, as requested"
            version = versions.add(
                ModelVersion(
                    domain=self.domain.name,
                    source="retrain",
                    parent_id=candidate.active_id,
                    theta=candidate.theta,
                    policy=candidate.policy,
                    metrics=candidate.metrics,
                    n_dialogs=n_dialogs,
                    note=None if activate else str(gate_record["reason"])[:512],
                    created_by=job.actor,
                    trigger=job.trigger,
                    data_window=candidate.data_window,
                    timings=None,
                    gate=json_safe(gate_record),
                    iteration=candidate.iteration,
                    dagger_beta=beta_for(self.settings, candidate.iteration, n_dialogs, horizon),
                    ended_total=candidate.ended_total,
                )
            )
            audit.record(
                job.actor,
                "model.retrain",
                f"model:{version.id}",
                trigger=job.trigger,
                base=candidate.base_id,
                gate=gate_record["decision"],
            )
            if activate:
                versions.set_active(version.id, job.actor)
                audit.record(job.actor, "model.activate", f"model:{version.id}", previous=current)
                if self.on_activated is not None:
                    # In the committing thread, before anything else can run a turn: a
                    # turn that sees the new version listed must not get the old one.
                    on_commit(session, self.on_activated)
            timings["write_seconds"] = time.perf_counter() - write_started
            timings["total_seconds"] = candidate.prepare_seconds + timings["write_seconds"]
            version.timings = timings
            session.flush()
            version_id = version.id
        status: Status = "activated" if activate else "stored"
        log.info(
            "retrain %s: version %s %s (%s)", job.trigger, version_id, status, gate_record["reason"]
        )
        return RetrainOutcome(
            status,
            str(gate_record["reason"]),
            version_id=version_id,
            seconds=timings["total_seconds"],
            n_dialogs=n_dialogs,
            metrics=candidate.metrics,
        )
