"""The turn loop's operations, one transaction each: load → turn engine → persist → emit.

Each public method loads the dialog (and its current turn) through the repository, asks
`ozmimic.dialogs.engine` what the request changes, writes that, and registers the engine's
effects (live events, long-poll wake-ups) to run once the transaction has committed: each
step once, in that order. Access checks, idempotent replays and the answers' shapes live
here; the rules of a turn live in the engine, the queries in the repository.
"""

from __future__ import annotations

import logging
import secrets
from collections.abc import Iterable, Mapping
from dataclasses import replace
from datetime import datetime, timedelta
from typing import Any

import numpy as np
from sqlalchemy.exc import IntegrityError
from sqlalchemy.orm import Session

from ozmimic.auth.principal import Principal
from ozmimic.auth.repository import AuditRepository
from ozmimic.db.base import aware, utcnow
from ozmimic.db.session import on_commit
from ozmimic.dialogs import engine
from ozmimic.dialogs.codec import check_evidence, evidence_of, stored_of_wire
from ozmimic.dialogs.engine import (
    DialogOpened,
    DialogState,
    Effect,
    Labelled,
    Scheduled,
    TurnOpening,
    TurnState,
    Wake,
)
from ozmimic.dialogs.idempotency import IdempotentRequest
from ozmimic.dialogs.label_history import record_turn_change
from ozmimic.dialogs.repository import DialogRepository, TurnLoopState, state_of
from ozmimic.dialogs.runtime import DialogsRuntime
from ozmimic.dialogs.schemas import (
    DecisionIn,
    DecisionResult,
    DialogCreate,
    DialogDetail,
    DialogOut,
    DialogUpdate,
    HoldIn,
    LabelIn,
    NextAction,
    ObservationIn,
    ObservationResult,
    Pending,
    TurnOut,
    UnlabeledTurn,
)
from ozmimic.errors import Conflict, Forbidden, NotFound
from ozmimic.orm import Turn

log = logging.getLogger("ozmimic.deadlines")

SYSTEM = Principal(kind="system", id=0, name="deadlines", role="admin")


def commit_due_proposals(runtime: DialogsRuntime, limit: int) -> int:
    """Commit every supervised proposal whose deadline has come.

    All due proposals go in one write transaction: deadlines cluster (robots that started
    together), and one transaction per proposal made the last of a cluster wait for the
    writer once per proposal before it (p99 far from its deadline). Should the batch fail
    (a broken row), each proposal is retried alone so the others still run."""
    with runtime.read_sessionmaker() as session:
        due = DialogRepository(session).due_dialogs(utcnow(), limit)
    if not due:
        return 0
    try:
        with runtime.sessionmaker.begin() as session:
            return DialogService(session, runtime, SYSTEM).commit_due_together(limit)
    except Exception:
        if len(due) == 1:
            raise
        log.exception("committing %d due proposals together failed; one at a time", len(due))
    committed = 0
    for dialog_id in due:
        try:
            with runtime.sessionmaker.begin() as session:
                committed += DialogService(session, runtime, SYSTEM).commit_due(dialog_id)
        except Exception:
            log.exception("committing the due proposal of dialog %d failed", dialog_id)
    return committed


def pending_out(dialog: DialogState, turn: TurnState | None) -> Pending | None:
    shown = engine.pending_of(dialog, turn)
    if shown is None:
        return None
    return Pending(turn=shown.turn, **shown.payload())


def _turn_state(turn: Turn) -> TurnState:
    return TurnState(
        turn.id,
        turn.turn,
        aware(turn.opened_at),
        turn.teacher_turn,
        turn.act,
        turn.summary_act,
        turn.speech_act,
        turn.source,
        turn.confidence,
        turn.decided_by,
        turn.label,
        turn.suggestion,
        None if turn.proposal_deadline is None else aware(turn.proposal_deadline),
        bool(turn.held),
    )


def dialog_out(columns: Mapping[str, Any], suggestion: dict[str, Any] | None) -> DialogOut:
    """A stored dialog as answered, from its values (as read, or as just inserted)."""
    return DialogOut(
        id=columns["id"],
        robot=columns["robot"],
        mode=columns["mode"],
        beta=columns["beta"],
        exhibit=columns["exhibit"],
        metadata=columns["meta"],
        status=columns["status"],
        turn=columns["current_turn"],
        belief=columns["marginals"],
        suggestion=suggestion,
        model_version_id=columns["model_version_id"],
        created_by=columns["created_by"],
        created_at=columns["created_at"],
        ended_at=columns.get("ended_at"),
        end_reason=columns.get("end_reason"),
    )


# The label queue shows the policy turns of open dialogs and of those ended this recently.
UNLABELED_RECENT = timedelta(hours=24)


def is_stale(dialog: Mapping[str, Any], stale_after_seconds: float, now: datetime) -> bool:
    """Open, and its robot silent for longer than ``stale_after_seconds`` (0: never)."""
    if dialog["status"] != "open" or stale_after_seconds <= 0:
        return False
    heard = dialog["last_activity_at"] or dialog["created_at"]
    return (now - aware(heard)).total_seconds() > stale_after_seconds


def turn_out(turn: Turn) -> TurnOut:
    out = TurnOut.model_validate(turn)
    out.belief = turn.marginals
    return out


class DialogService:
    """Dialog operations for one request: its session, the runtime and the caller."""

    def __init__(self, session: Session, runtime: DialogsRuntime, principal: Principal) -> None:
        self.session = session
        self.runtime = runtime
        self.domain = runtime.domain
        self.principal = principal
        self.dialogs = DialogRepository(session)

    # ---- load -------------------------------------------------------------------------------
    def _check_robot_access(self, dialog: DialogState) -> None:
        if self.principal.role == "robot" and dialog.robot != self.principal.robot:
            raise Forbidden(f"this robot token may not act on dialog {dialog.id}")

    def _load_answer(self, dialog_id: int) -> dict[str, Any]:
        """The stored dialog as answers show it (for reading: no lock, no turn)."""
        values = self.dialogs.answer_values(dialog_id)
        if values is None:
            raise NotFound(f"no dialog with id {dialog_id}", field="dialog_id")
        self._check_robot_access(state_of(values))
        return values

    def _load_turn_loop(
        self,
        dialog_id: int,
        *,
        lock: bool = False,
        belief: bool = False,
        request: IdempotentRequest | None = None,
        suggestion: bool = False,
    ) -> TurnLoopState:
        """The dialog and its current turn (and the answer stored for ``request``'s key)."""
        loaded = self.dialogs.turn_loop_state(
            dialog_id,
            lock=lock,
            belief=belief,
            idempotency=request.lookup if request is not None else None,
            suggestion=suggestion,
        )
        if loaded is None:
            raise NotFound(f"no dialog with id {dialog_id}", field="dialog_id")
        self._check_robot_access(loaded.dialog)
        return loaded

    # ---- persist and emit -------------------------------------------------------------------
    def _insert_turn(self, dialog_id: int, opening: TurnOpening) -> None:
        try:
            self.dialogs.add_turn({"dialog_id": dialog_id, **opening.row})
        except IntegrityError as error:
            raise Conflict(
                f"turn {opening.turn.turn} of dialog {dialog_id} was opened concurrently; retry",
                field="turn",
            ) from error

    def _emit(self, dialog_id: int, robot: str, effects: Iterable[Effect]) -> None:
        """Send ``effects`` in their order once the transaction has committed (never on a
        rollback: nobody hears of a turn that was not stored)."""
        bus, waiters = self.runtime.bus, self.runtime.waiters
        prepared: list[tuple[str | None, int, Any]] = []
        alarm = False
        for effect in effects:
            if isinstance(effect, Scheduled):
                alarm = True
            elif isinstance(effect, Wake):
                action = None if effect.turn is None else self._next_action_of(effect.turn)
                prepared.append((None, 0, action))
            else:
                prepared.append((effect.EVENT, effect.turn, effect.payload()))

        def publish() -> None:
            if alarm:  # the deadline worker sleeps until the nearest deadline: a new one
                self.runtime.deadline_alarm.ring()
            for event, turn, value in prepared:
                if event is None:
                    # The decided act goes straight to parked long-polls: no second read.
                    waiters.notify(dialog_id, value)
                else:
                    bus.publish(event, dialog_id, turn, robot, **value)

        on_commit(self.session, publish)

    def _next_action_of(self, turn: TurnState) -> NextAction:
        assert turn.act is not None
        return NextAction(
            turn=turn.turn,
            action=turn.act,
            summary_act=turn.summary_act or self.domain.summary_of(turn.act),
            speech_act=turn.speech_act,
            source=turn.source,
            confidence=turn.confidence,
        )

    @property
    def _countdown(self) -> float:
        return float(self.runtime.settings.supervised_countdown_seconds)

    # ---- opening a dialog -------------------------------------------------------------------
    def open(self, body: DialogCreate, request: IdempotentRequest) -> tuple[int, DialogOut]:
        if self.principal.role == "robot" and body.robot != self.principal.robot:
            raise Forbidden(
                f"this token acts for robot {self.principal.robot!r}, not {body.robot!r}",
                field="robot",
            )
        replay = request.replay(self.session)
        if replay is not None:
            return replay[0], DialogOut.model_validate(replay[1])
        opening = engine.open_dialog(
            robot=body.robot,
            mode=body.mode,
            beta=body.beta,
            exhibit=body.exhibit,
            metadata=body.metadata,
            seed=secrets.randbits(31) if body.seed is None else body.seed,
            created_by=self.principal.label,
            model=self.runtime.models.current(self.session),
            domain=self.domain,
            now=utcnow(),
            countdown_seconds=self._countdown,
        )
        dialog_id = self.dialogs.insert(opening.row)
        self._insert_turn(dialog_id, opening.first)
        out = dialog_out({**opening.row, "id": dialog_id}, opening.first.turn.suggestion)
        out.pending = pending_out(opening.dialog, opening.first.turn)
        answer = out.model_dump(mode="json")
        request.remember(self.session, 201, answer)
        # The dialog first, so that consoles hear of it before its first suggestion.
        self._emit(dialog_id, body.robot, (DialogOpened(1, answer), *opening.first.effects))
        return 201, out

    # ---- robot side -------------------------------------------------------------------------
    def next_action(self, dialog_id: int) -> NextAction | None:
        loaded = self._load_turn_loop(dialog_id)
        turn = engine.next_act(loaded.dialog, loaded.turn)
        return None if turn is None else self._next_action_of(turn)

    def _evidence(self, body: ObservationIn) -> tuple[dict[str, Any], Any]:
        """The observation as stored, and as the filter's evidence (checked on the domain)."""
        observation = stored_of_wire(body.model_dump(mode="json"))
        evidence = evidence_of(observation)
        check_evidence(evidence, self.domain)
        return observation, evidence

    def observe(
        self, dialog_id: int, body: ObservationIn, request: IdempotentRequest
    ) -> ObservationResult:
        loaded = self._load_turn_loop(dialog_id, lock=True, belief=True, request=request)
        replay = request.replay_of(loaded.answer)
        if replay is not None:
            return ObservationResult.model_validate(replay[1])
        observation, evidence = self._evidence(body)
        dialog = loaded.dialog
        step = engine.apply_observation(
            dialog,
            loaded.turn,
            body.turn,
            observation,
            evidence,
            self.runtime.models.current(self.session),
            self.domain,
            utcnow(),
            self._countdown,
        )
        self.dialogs.update_turn(step.turn_id, step.turn_values)
        # The robot was heard from: in the advance's own write, not a statement of its own.
        advance = {**step.dialog_values, "last_activity_at": utcnow(), "stale_at": None}
        if not self.dialogs.advance(dialog.id, body.turn, advance):
            raise Conflict(
                f"turn {body.turn} was observed concurrently; fetch the dialog and retry",
                field="turn",
            )
        if step.next is not None:
            self._insert_turn(dialog.id, step.next)
        result = ObservationResult(
            turn=body.turn,
            belief=step.belief,
            suggestion=None if step.next is None else step.next.turn.suggestion,
            done=step.done,
            next_turn=None if step.next is None else step.next.turn.turn,
            pending=None if step.next is None else pending_out(dialog, step.next.turn),
        )
        request.remember(self.session, 200, result.model_dump(mode="json"))
        self._emit(dialog.id, dialog.robot, step.effects)
        return result

    # ---- wizard side ------------------------------------------------------------------------
    def decide(
        self, dialog_id: int, body: DecisionIn, request: IdempotentRequest
    ) -> DecisionResult:
        engine.check_act(self.domain, body.action, "action")
        loaded = self._load_turn_loop(dialog_id, lock=True, request=request, suggestion=True)
        replay = request.replay_of(loaded.answer)
        if replay is not None:
            return DecisionResult.model_validate(replay[1])
        dialog = loaded.dialog
        step = engine.apply_decision(
            dialog,
            loaded.turn,
            body.turn,
            body.action,
            body.speech_act,
            self.principal.label,
            self.domain,
            utcnow(),
            accept=body.accept or body.provenance == "accept",
            reason=body.reason,
        )
        self.dialogs.update_turn(step.turn.id, step.turn_values)
        result = DecisionResult(
            turn=body.turn,
            action=step.turn.act or body.action,
            executed=step.executed,
            source=step.turn.source or "wizard",
            label=body.action,
        )
        request.remember(self.session, 200, result.model_dump(mode="json"))
        self._emit(dialog.id, dialog.robot, step.effects)
        return result

    def label(self, dialog_id: int, number: int, body: LabelIn) -> TurnOut:
        if body.label is not None:
            engine.check_act(self.domain, body.label, "label")
        dialog = self._load_turn_loop(dialog_id, lock=True).dialog
        turn = self.dialogs.turn(dialog.id, number)
        if turn is None:
            raise NotFound(f"dialog {dialog_id} has no turn {number}", field="turn")
        AuditRepository(self.session).record(
            self.principal.label,
            "label.edit",
            f"dialog:{dialog_id}/turn:{number}",
            old=turn.label,
            new=body.label,
            excluded=body.excluded,
        )
        # The workbench's label history keeps the value being replaced.
        record_turn_change(
            self.session,
            turn,
            self.principal.label,
            label=body.label,
            reason=body.reason,
            excluded=body.excluded,
        )
        values: dict[str, Any] = {
            "label": body.label,
            "label_by": self.principal.label,
            "label_at": utcnow(),
            "label_reason": body.reason,
        }
        if body.excluded is not None:
            values["excluded"] = body.excluded
        self.dialogs.update_turn(turn.id, values)
        self.session.refresh(turn)
        self._emit(dialog.id, dialog.robot, (Labelled(number, body.label),))
        return turn_out(turn)

    def update(self, dialog_id: int, body: DialogUpdate) -> DialogOut:
        loaded = self._load_turn_loop(dialog_id, lock=True, suggestion=True)
        dialog = loaded.dialog
        engine.check_open(dialog.id, dialog.status)
        # The active version as stored (not as cached), read only when it matters.
        has_policy = body.mode != "autonomous" or (
            self.runtime.models.get(self.session).policy is not None
        )
        mode, beta = engine.mode_change(dialog.mode, dialog.beta, body.mode, body.beta, has_policy)
        AuditRepository(self.session).record(
            self.principal.label,
            "dialog.mode",
            f"dialog:{dialog_id}",
            mode=body.mode,
            beta=body.beta,
            previous_mode=dialog.mode,
            previous_beta=dialog.beta,
        )
        self.dialogs.update_dialog(dialog.id, {"mode": mode, "beta": beta})
        switched = replace(dialog, mode=mode, beta=beta)
        changed = engine.ModeChanged(dialog.current_turn, mode, beta, dialog.mode)
        self._emit(dialog.id, dialog.robot, [changed])
        turn = loaded.turn
        if turn is not None and turn.act is None:
            turn = self._act_on_waiting_turn(switched, turn)
        return self._answer(switched, turn)

    def _act_on_waiting_turn(self, dialog: DialogState, turn: TurnState) -> TurnState:
        """A mode switch acts on the undecided current turn: the policy takes it, proposes
        for it, or a proposal is withdrawn."""
        suggestion = turn.suggestion
        model = self.runtime.models.current(self.session)
        if suggestion is None and dialog.mode in ("autonomous", "supervised"):
            features = self.dialogs.turn(dialog.id, turn.turn)
            if features is not None and features.features is not None:
                suggestion = model.suggest(np.asarray(features.features, dtype=float))
        change = engine.take_current_turn(
            dialog,
            turn,
            suggestion,
            model.version_id,
            self.domain,
            utcnow(),
            self._countdown,
        )
        if change is None:
            return turn
        self.dialogs.update_turn(turn.id, change.turn_values)
        self._emit(dialog.id, dialog.robot, change.effects)
        return change.turn

    def end(self, dialog_id: int, reason: str | None) -> DialogOut:
        loaded = self._load_turn_loop(dialog_id, lock=True, suggestion=True)
        dialog = loaded.dialog
        if dialog.status == "open":
            values, effects = engine.end_dialog(dialog.current_turn, reason, utcnow())
            self.dialogs.update_dialog(dialog.id, values)
            dialog = replace(dialog, status=values["status"])
            self._emit(dialog.id, dialog.robot, effects)
        return self._answer(dialog, loaded.turn)

    def _answer(self, dialog: DialogState, turn: TurnState | None) -> DialogOut:
        """The dialog as stored once this request's writes are in, with ``turn``'s
        suggestion and proposal."""
        values = self.dialogs.answer_values(dialog.id)
        assert values is not None  # loaded (and locked) by this request
        out = dialog_out(values, None if turn is None else turn.suggestion)
        out.pending = pending_out(dialog, turn)
        return out

    # ---- reading ----------------------------------------------------------------------------
    def detail(self, dialog_id: int) -> DialogDetail:
        values = self._load_answer(dialog_id)
        turns = self.dialogs.turns(dialog_id)
        current = next((t for t in turns if t.turn == values["current_turn"]), None)
        out = self._with_lifecycle(
            dialog_out(values, current.suggestion if current is not None else None), values
        )
        out.pending = pending_out(
            state_of(values), None if current is None else _turn_state(current)
        )
        return DialogDetail(**out.model_dump(), turns=[turn_out(t) for t in turns])

    # ---- supervised -------------------------------------------------------------------------
    def hold(self, dialog_id: int, body: HoldIn) -> DialogOut:
        """Stop the clock of the current turn's proposal until a wizard decides."""
        loaded = self._load_turn_loop(dialog_id, lock=True, suggestion=True)
        change = engine.hold(loaded.dialog, loaded.turn, body.turn)
        self.dialogs.update_turn(change.turn.id, change.turn_values)
        self._emit(loaded.dialog.id, loaded.dialog.robot, change.effects)
        return self._answer(loaded.dialog, change.turn)

    def commit_due(self, dialog_id: int) -> bool:
        """The current turn's proposal executed if its deadline has come and nobody decided
        or held it (compare-and-set: exactly one replica commits it)."""
        loaded = self.dialogs.turn_loop_state(dialog_id, lock=True, suggestion=True)
        if loaded is None or loaded.turn is None:
            return False
        row = self.dialogs.turn(dialog_id, loaded.turn.turn)
        version = None if row is None else row.model_version_id
        return self._commit_proposal(loaded.dialog, loaded.turn, version, utcnow())

    def commit_due_together(self, limit: int) -> int:
        """Every proposal due now (at most ``limit``), read together and committed in this
        transaction; how many this process committed."""
        now = utcnow()
        due = self.dialogs.due_proposals(now, limit)
        return sum(self._commit_proposal(d.dialog, d.turn, d.model_version_id, now) for d in due)

    def _commit_proposal(
        self, dialog: DialogState, turn: TurnState, version: int | None, now: datetime
    ) -> bool:
        due = (
            dialog.status == "open"
            and dialog.mode == "supervised"
            and turn.act is None
            and not turn.held
            and turn.suggestion is not None
            and turn.proposal_deadline is not None
            and turn.proposal_deadline <= now
        )
        if not due:
            return False
        change = engine.commit_at_deadline(dialog, turn, version, self.domain, now)
        if not self.dialogs.commit_proposal(turn.id, change.turn_values, now):
            return False
        self._emit(dialog.id, dialog.robot, change.effects)
        return True

    def _with_lifecycle(self, out: DialogOut, dialog: Mapping[str, Any]) -> DialogOut:
        out.last_activity_at = dialog["last_activity_at"] or dialog["created_at"]
        out.stale = is_stale(dialog, self.runtime.settings.stale_after_seconds, utcnow())
        return out

    def unlabeled(self, dialog_id: int | None, limit: int) -> list[UnlabeledTurn]:
        """The label queue: policy turns nobody has labelled yet, oldest first."""
        if dialog_id is not None:
            self._load_answer(dialog_id)
        rows = self.dialogs.unlabeled_policy_turns(dialog_id, utcnow() - UNLABELED_RECENT, limit)
        return [
            UnlabeledTurn(
                dialog_id=row.turn.dialog_id,
                robot=row.robot,
                dialog_status=row.dialog_status,
                turn=row.turn.turn,
                act=row.turn.act or "",
                speech_act=row.turn.speech_act,
                confidence=row.turn.confidence,
                decided_by=row.turn.decided_by,
                decided_at=row.turn.decided_at,
                suggestion=row.turn.suggestion,
                belief=row.previous_marginals,
            )
            for row in rows
        ]

    def list(
        self, robot: str | None, status: str | None, limit: int, offset: int
    ) -> list[DialogOut]:
        if self.principal.role == "robot":
            robot = self.principal.robot
        found = self.dialogs.search(robot, status, limit, offset)
        return [self._with_lifecycle(dialog_out(values, None), values) for values in found]
