"""The turn loop: open a dialog, decide acts (wizard or policy), take observations.

Each public method is one transaction (the request's); events and long-poll wake-ups are
sent only after it commits.
"""

from __future__ import annotations

import random
import secrets
from types import SimpleNamespace
from typing import Any

from sqlalchemy.exc import IntegrityError
from sqlalchemy.orm import Session

from ozmimic.auth.principal import Principal
from ozmimic.db.base import aware, utcnow
from ozmimic.db.session import on_commit
from ozmimic.dialogs.idempotency import IdempotentRequest
from ozmimic.dialogs.repository import (
    DialogRepository,
    LoopDialog,
    LoopTurn,
    TurnLoopState,
)
from ozmimic.dialogs.schemas import (
    DecisionIn,
    DecisionResult,
    DialogCreate,
    DialogDetail,
    DialogOut,
    DialogUpdate,
    LabelIn,
    NextAction,
    ObservationIn,
    ObservationResult,
    TurnOut,
)
from ozmimic.errors import Conflict, Forbidden, InvalidInput, NotFound
from ozmimic.models import Dialog, Turn
from ozmimic.models_registry.cache import LoadedModel
from ozmimic.runtime import Runtime

DEFAULT_BETA = {"wizard": 1.0, "dagger": 0.5, "autonomous": 0.0}


def marginals_json(marginals: dict[str, Any]) -> dict[str, dict[str, float]]:
    return {var: {str(k): float(p) for k, p in dist.items()} for var, dist in marginals.items()}


def dialog_out(dialog: Dialog | SimpleNamespace, suggestion: dict[str, Any] | None) -> DialogOut:
    return DialogOut(
        id=dialog.id,
        robot=dialog.robot,
        mode=dialog.mode,
        beta=dialog.beta,
        exhibit=dialog.exhibit,
        metadata=dialog.meta,
        status=dialog.status,
        turn=dialog.current_turn,
        belief=dialog.marginals,
        suggestion=suggestion,
        model_version_id=dialog.model_version_id,
        created_by=dialog.created_by,
        created_at=dialog.created_at,
        ended_at=dialog.ended_at,
        end_reason=dialog.end_reason,
    )


def turn_out(turn: Turn) -> TurnOut:
    out = TurnOut.model_validate(turn)
    out.belief = turn.marginals
    return out


class DialogService:
    """Dialog operations for one request: its session, the runtime and the caller."""

    def __init__(self, session: Session, runtime: Runtime, principal: Principal) -> None:
        self.session = session
        self.runtime = runtime
        self.domain = runtime.domain
        self.principal = principal
        self.dialogs = DialogRepository(session)

    # ---- access -------------------------------------------------------------------------
    def _check_robot_access(self, dialog: Dialog | LoopDialog) -> None:
        if self.principal.role == "robot" and dialog.robot != self.principal.robot:
            raise Forbidden(f"this robot token may not act on dialog {dialog.id}")

    def _load(self, dialog_id: int, *, lock: bool = False) -> Dialog:
        dialog = self.dialogs.get(dialog_id, lock=lock)
        if dialog is None:
            raise NotFound(f"no dialog with id {dialog_id}", field="dialog_id")
        self._check_robot_access(dialog)
        return dialog

    def _load_turn_loop(
        self,
        dialog_id: int,
        *,
        lock: bool = False,
        belief: bool = False,
        request: IdempotentRequest | None = None,
    ) -> TurnLoopState:
        """The dialog and its current turn (and the answer stored for ``request``'s key)."""
        loaded = self.dialogs.turn_loop_state(
            dialog_id,
            lock=lock,
            belief=belief,
            idempotency=request.lookup if request is not None else None,
        )
        if loaded is None:
            raise NotFound(f"no dialog with id {dialog_id}", field="dialog_id")
        self._check_robot_access(loaded.dialog)
        return loaded

    def _open_only(self, dialog: Dialog | LoopDialog) -> None:
        if dialog.status != "open":
            raise Conflict(f"dialog {dialog.id} has ended", field="dialog_id", status="ended")

    def _current_turn(self, dialog: LoopDialog, turn: int, current: LoopTurn | None) -> LoopTurn:
        """``current``: the row of the dialog's current turn, loaded with the dialog."""
        if turn != dialog.current_turn:
            raise Conflict(
                f"turn {turn} is not current; the current turn is {dialog.current_turn}",
                field="turn",
                current_turn=dialog.current_turn,
            )
        if current is None:  # only a broken database gets here
            raise Conflict(f"turn {turn} of dialog {dialog.id} is missing", field="turn")
        return current

    def _check_act(self, act: str, field: str) -> None:
        if act not in self.domain.system_act_names:
            known = ", ".join(self.domain.system_act_names)
            raise InvalidInput(f"{field}: unknown act {act!r}; known acts: {known}", field=field)

    # ---- opening a dialog and its turns -----------------------------------------------------
    def open(self, body: DialogCreate, request: IdempotentRequest) -> tuple[int, DialogOut]:
        if self.principal.role == "robot" and body.robot != self.principal.robot:
            raise Forbidden(
                f"this token acts for robot {self.principal.robot!r}, not {body.robot!r}",
                field="robot",
            )
        replay = request.replay(self.session)
        if replay is not None:
            return replay[0], DialogOut.model_validate(replay[1])
        loaded = self.runtime.models.current(self.session)
        if body.mode == "autonomous" and loaded.policy is None:
            raise Conflict(
                "no trained policy is active yet: open the dialog in wizard or dagger mode "
                "(or retrain) before running autonomously",
                field="mode",
            )
        beta = DEFAULT_BETA[body.mode] if body.beta is None else body.beta
        if body.mode == "dagger" and body.beta is None and loaded.dagger_beta is not None:
            beta = loaded.dagger_beta  # β_i of Algorithm 1, set by the retrain
        if body.mode == "wizard":
            beta = 1.0
        state = loaded.tracker.initial_state()
        posterior = loaded.tracker.posterior(state)
        marginals = marginals_json(posterior.marginals)
        row: dict[str, Any] = {
            "robot": body.robot,
            "mode": body.mode,
            "beta": beta,
            "exhibit": body.exhibit,
            "meta": body.metadata,
            "status": "open",
            "current_turn": 1,
            "belief": state.to_dict(),
            "marginals": marginals,
            "seed": secrets.randbits(31) if body.seed is None else body.seed,
            "model_version_id": loaded.version_id,
            "created_by": self.principal.label,
            "created_at": utcnow(),
            "excluded": False,
        }
        dialog_id = self.dialogs.insert(row)
        dialog = LoopDialog(
            dialog_id, body.robot, body.mode, beta, "open", 1, row["seed"], row["belief"]
        )
        # Registered first so that consoles hear of the dialog before its first suggestion.
        opened: dict[str, Any] = {}
        bus, robot = self.runtime.bus, body.robot
        on_commit(
            self.session,
            lambda: bus.publish("dialog.opened", dialog_id, 1, robot, dialog=opened),
        )
        first = self._open_turn(dialog, 1, posterior, loaded)
        # The row as inserted, plus what the database fills in, read like the ORM's Dialog.
        inserted = SimpleNamespace(id=dialog_id, ended_at=None, end_reason=None, **row)
        out = dialog_out(inserted, first.suggestion)
        answer = out.model_dump(mode="json")
        opened.update(answer)
        request.remember(self.session, 201, answer)
        return 201, out

    def _open_turn(
        self, dialog: Dialog | LoopDialog, number: int, posterior: Any, loaded: LoadedModel
    ) -> LoopTurn:
        """Make turn `number` current; a policy turn is decided at once."""
        suggestion = loaded.suggest(posterior.features)
        opened_at = utcnow()
        row: dict[str, Any] = {
            "dialog_id": dialog.id,
            "turn": number,
            "opened_at": opened_at,
            "model_version_id": loaded.version_id,
            "features": [float(x) for x in posterior.features],
            "suggestion": suggestion,
            "excluded": False,
        }
        if dialog.mode == "dagger":
            # Seeded by dialog and turn so the draw is reproducible and stored with the turn.
            row["beta_coin"] = coin = random.Random(f"{dialog.seed}:{number}").random()
            teacher_turn = suggestion is None or coin < dialog.beta
        else:
            # autonomous falls back to the wizard only if the active version lost its policy.
            teacher_turn = dialog.mode == "wizard" or suggestion is None
        row["teacher_turn"] = teacher_turn
        turn = LoopTurn.opened(number, opened_at, teacher_turn, suggestion)
        if not teacher_turn and suggestion is not None:
            policy = f"policy:v{loaded.version_id}"
            decision = self._decision(turn, suggestion["action"], None, "policy", policy)
            decision["confidence"] = suggestion["confidence"]
            row.update(decision)
            turn.apply(decision)
        try:
            turn.id = self.dialogs.add_turn(row)
        except IntegrityError as error:
            raise Conflict(
                f"turn {number} of dialog {dialog.id} was opened concurrently; retry",
                field="turn",
            ) from error
        self._announce_turn(dialog, turn)
        return turn

    def _decision(
        self, turn: LoopTurn, act: str, speech_act: str | None, source: str, decided_by: str
    ) -> dict[str, Any]:
        """The columns that record the act of ``turn``."""
        now = utcnow()
        return {
            "act": act,
            "summary_act": self.domain.summary_of(act),
            "speech_act": speech_act,
            "source": source,
            "decided_by": decided_by,
            "decided_at": now,
            "decision_latency_ms": (now - aware(turn.opened_at)).total_seconds() * 1000.0,
        }

    def _announce_turn(self, dialog: Dialog | LoopDialog, turn: LoopTurn) -> None:
        bus, waiters = self.runtime.bus, self.runtime.waiters
        dialog_id, robot, number = dialog.id, dialog.robot, turn.turn
        suggestion, teacher_turn = turn.suggestion, turn.teacher_turn
        decision = self._decision_payload(turn) if turn.act is not None else None
        action = self._next_action_of(turn) if turn.act is not None else None

        def publish() -> None:
            bus.publish(
                "suggestion",
                dialog_id,
                number,
                robot,
                suggestion=suggestion,
                teacher_turn=teacher_turn,
                decided=decision is not None,
            )
            if decision is not None:
                waiters.notify(dialog_id, action)
                bus.publish("decision", dialog_id, number, robot, **decision)

        on_commit(self.session, publish)

    @staticmethod
    def _decision_payload(turn: LoopTurn) -> dict[str, Any]:
        return {
            "action": turn.act,
            "summary_act": turn.summary_act,
            "speech_act": turn.speech_act,
            "source": turn.source,
            "confidence": turn.confidence,
            "executed": True,
            "label": turn.label,
            "decided_by": turn.decided_by,
        }

    # ---- robot side --------------------------------------------------------------------------
    def _next_action_of(self, turn: LoopTurn) -> NextAction:
        assert turn.act is not None
        return NextAction(
            turn=turn.turn,
            action=turn.act,
            summary_act=turn.summary_act or self.domain.summary_of(turn.act),
            speech_act=turn.speech_act,
            source=turn.source,
            confidence=turn.confidence,
        )

    def next_action(self, dialog_id: int) -> NextAction | None:
        loaded = self._load_turn_loop(dialog_id)
        dialog, turn = loaded.dialog, loaded.turn
        self._open_only(dialog)
        if turn is None or turn.act is None:
            return None
        return self._next_action_of(turn)

    def _evidence(self, body: ObservationIn) -> Any:
        from ozmimic.belief import Evidence

        user_act: str | dict[str, float] | None
        if isinstance(body.user_act, list):
            for index, item in enumerate(body.user_act):
                self._check_user_act(item.act, f"user_act[{index}].act")
            user_act = {item.act: item.p for item in body.user_act}
        else:
            if body.user_act is not None:
                self._check_user_act(body.user_act, "user_act")
            user_act = body.user_act
        for name in ("o_more", "o_quest"):
            value = getattr(body, name)
            states = self.domain.variables[name].states
            for state in [value] if isinstance(value, str) else (value or {}):
                if state not in states:
                    raise InvalidInput(
                        f"{name}: unknown value {state!r}; known values: {', '.join(states)}",
                        field=name,
                    )
        attention = float(body.attention) if isinstance(body.attention, float) else body.attention
        return Evidence(
            user_act=user_act, attention=attention, o_more=body.o_more, o_quest=body.o_quest
        )

    def _check_user_act(self, act: str, field: str) -> None:
        if act not in self.domain.user_act_names:
            known = ", ".join(self.domain.user_act_names)
            raise InvalidInput(f"{field}: unknown user act {act!r}; known: {known}", field=field)

    def observe(
        self, dialog_id: int, body: ObservationIn, request: IdempotentRequest
    ) -> ObservationResult:
        from ozmimic.belief import BeliefState, ImpossibleEvidenceError

        loaded_state = self._load_turn_loop(dialog_id, lock=True, belief=True, request=request)
        dialog, current = loaded_state.dialog, loaded_state.turn
        replay = request.replay_of(loaded_state.answer)
        if replay is not None:
            return ObservationResult.model_validate(replay[1])
        evidence = self._evidence(body)
        self._open_only(dialog)
        turn = self._current_turn(dialog, body.turn, current)
        if turn.act is None:
            raise Conflict(
                f"the act of turn {body.turn} is not decided yet; poll next-action first",
                field="turn",
                current_turn=dialog.current_turn,
            )
        loaded = self.runtime.models.current(self.session)
        assert dialog.belief is not None  # read with belief=True
        state = BeliefState.from_dict(dialog.belief)
        try:
            state, posterior = loaded.tracker.update(state, act=turn.act, evidence=evidence)
        except ImpossibleEvidenceError as error:
            raise InvalidInput(
                f"observation impossible under the model: {error}", field="observation"
            ) from error
        marginals = marginals_json(posterior.marginals)
        belief = state.to_dict()
        observation = body.model_dump(mode="json", exclude={"turn"}, exclude_none=True)
        self.dialogs.update_turn(
            turn,
            observation=observation,
            observed_at=utcnow(),
            belief_state=belief,
            marginals=marginals,
        )
        done = turn.act == self.domain.end_act
        values: dict[str, Any] = {"belief": belief, "marginals": marginals}
        if done:
            values.update(status="ended", ended_at=utcnow(), end_reason="end_act")
        else:
            values.update(current_turn=body.turn + 1)
        if not self.dialogs.advance(dialog.id, body.turn, **values):
            raise Conflict(
                f"turn {body.turn} was observed concurrently; fetch the dialog and retry",
                field="turn",
            )
        self._announce_observation(dialog, turn.turn, observation, marginals, done)
        suggestion = None
        if not done:
            next_turn = self._open_turn(dialog, body.turn + 1, posterior, loaded)
            suggestion = next_turn.suggestion
        result = ObservationResult(
            turn=body.turn,
            belief=marginals,
            suggestion=suggestion,
            done=done,
            next_turn=None if done else body.turn + 1,
        )
        request.remember(self.session, 200, result.model_dump(mode="json"))
        return result

    def _announce_observation(
        self,
        dialog: LoopDialog,
        number: int,
        observation: dict[str, Any],
        marginals: dict[str, Any],
        done: bool,
    ) -> None:
        bus, waiters = self.runtime.bus, self.runtime.waiters
        dialog_id, robot = dialog.id, dialog.robot

        def publish() -> None:
            bus.publish(
                "observation",
                dialog_id,
                number,
                robot,
                observation=observation,
                belief=marginals,
                done=done,
            )
            if done:
                bus.publish("dialog.ended", dialog_id, number, robot, reason="end_act")
                waiters.notify(dialog_id)

        on_commit(self.session, publish)

    # ---- wizard side ------------------------------------------------------------------------
    def decide(
        self, dialog_id: int, body: DecisionIn, request: IdempotentRequest
    ) -> DecisionResult:
        self._check_act(body.action, "action")
        loaded = self._load_turn_loop(dialog_id, lock=True, request=request)
        dialog, current = loaded.dialog, loaded.turn
        replay = request.replay_of(loaded.answer)
        if replay is not None:
            return DecisionResult.model_validate(replay[1])
        self._open_only(dialog)
        turn = self._current_turn(dialog, body.turn, current)
        values: dict[str, Any] = {
            "label": body.action,
            "label_by": self.principal.label,
            "label_at": utcnow(),
        }
        executed = bool(turn.teacher_turn)
        if executed:
            if turn.act is not None:
                raise Conflict(
                    f"turn {body.turn} is already decided ({turn.act!r}); "
                    "change its label with PUT .../turns/{turn}/label",
                    field="turn",
                    current_turn=dialog.current_turn,
                )
            decision = self._decision(
                turn, body.action, body.speech_act, "wizard", self.principal.label
            )
            values.update(decision)
        self.dialogs.update_turn(turn, **values)
        result = DecisionResult(
            turn=body.turn,
            action=turn.act or body.action,
            executed=executed,
            source=turn.source or "wizard",
            label=body.action,
        )
        request.remember(self.session, 200, result.model_dump(mode="json"))
        payload = self._decision_payload(turn)
        payload.update(executed=executed, label=body.action)
        action = self._next_action_of(turn) if executed else None
        bus, waiters = self.runtime.bus, self.runtime.waiters
        dialog_id, robot = dialog.id, dialog.robot

        def publish() -> None:
            # The decided act goes straight to parked long-polls: no second database read.
            if executed:
                waiters.notify(dialog_id, action)
            bus.publish("decision", dialog_id, body.turn, robot, **payload)

        on_commit(self.session, publish)
        return result

    def label(self, dialog_id: int, number: int, body: LabelIn) -> TurnOut:
        if body.label is not None:
            self._check_act(body.label, "label")
        dialog = self._load(dialog_id, lock=True)
        turn = self.dialogs.turn(dialog.id, number)
        if turn is None:
            raise NotFound(f"dialog {dialog_id} has no turn {number}", field="turn")
        from ozmimic.auth.repository import AuditRepository

        AuditRepository(self.session).record(
            self.principal.label,
            "label.edit",
            f"dialog:{dialog_id}/turn:{number}",
            old=turn.label,
            new=body.label,
            excluded=body.excluded,
        )
        from ozmimic.review.history import record_turn_change

        # The workbench's label history keeps the value being replaced.
        record_turn_change(
            self.session,
            turn,
            self.principal.label,
            label=body.label,
            reason=body.reason,
            excluded=body.excluded,
        )
        turn.label, turn.label_by, turn.label_at = body.label, self.principal.label, utcnow()
        turn.label_reason = body.reason
        if body.excluded is not None:
            turn.excluded = body.excluded
        self.session.flush()
        bus, label = self.runtime.bus, body.label
        robot = dialog.robot
        on_commit(
            self.session,
            lambda: bus.publish("label", dialog_id, number, robot, label=label),
        )
        return turn_out(turn)

    def update(self, dialog_id: int, body: DialogUpdate) -> DialogOut:
        dialog = self._load(dialog_id, lock=True)
        self._open_only(dialog)
        if body.mode == "autonomous" and self.runtime.models.get(self.session).policy is None:
            raise Conflict(
                "no trained policy is active yet: a dialog cannot run autonomously", field="mode"
            )
        from ozmimic.auth.repository import AuditRepository

        AuditRepository(self.session).record(
            self.principal.label,
            "dialog.mode",
            f"dialog:{dialog_id}",
            mode=body.mode,
            beta=body.beta,
            previous_mode=dialog.mode,
            previous_beta=dialog.beta,
        )
        if body.mode is not None:
            dialog.mode = body.mode
        if body.beta is not None:
            dialog.beta = body.beta
        if dialog.mode == "wizard":
            dialog.beta = 1.0
        self.session.flush()
        return dialog_out(dialog, self._suggestion_of_current(dialog))

    def end(self, dialog_id: int, reason: str | None) -> DialogOut:
        dialog = self._load(dialog_id, lock=True)
        if dialog.status == "open":
            dialog.status = "ended"
            dialog.ended_at = utcnow()
            dialog.end_reason = reason or "requested"
            self.session.flush()
            bus, waiters = self.runtime.bus, self.runtime.waiters
            number, robot, why = dialog.current_turn, dialog.robot, dialog.end_reason

            def publish() -> None:
                bus.publish("dialog.ended", dialog_id, number, robot, reason=why)
                waiters.notify(dialog_id)

            on_commit(self.session, publish)
        return dialog_out(dialog, self._suggestion_of_current(dialog))

    def _suggestion_of_current(self, dialog: Dialog) -> dict[str, Any] | None:
        current = self.dialogs.turn(dialog.id, dialog.current_turn)
        return current.suggestion if current is not None else None

    # ---- reading -----------------------------------------------------------------------------
    def detail(self, dialog_id: int) -> DialogDetail:
        dialog = self._load(dialog_id)
        turns = self.dialogs.turns(dialog.id)
        current = next((t for t in turns if t.turn == dialog.current_turn), None)
        return DialogDetail(
            **dialog_out(dialog, current.suggestion if current is not None else None).model_dump(),
            turns=[turn_out(t) for t in turns],
        )

    def list(
        self, robot: str | None, status: str | None, limit: int, offset: int
    ) -> list[DialogOut]:
        if self.principal.role == "robot":
            robot = self.principal.robot
        dialogs = self.dialogs.search(robot, status, limit, offset)
        return [dialog_out(d, None) for d in dialogs]
