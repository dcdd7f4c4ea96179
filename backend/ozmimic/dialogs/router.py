"""/api/v1/dialogs: the robot contract (v1) and the wizard's decisions."""

from __future__ import annotations

import asyncio
import contextlib
from typing import Annotated, Any, Literal

from fastapi import APIRouter, Depends, Header, Path, Query, Request, Response, status

from ozmimic.auth.deps import RequireRole
from ozmimic.auth.principal import Principal
from ozmimic.bus.waiters import SHUTTING_DOWN
from ozmimic.db.session import (
    ReadSessionDep,
    SessionDep,
    UnitOfWorkRoute,
    queued_writer,
    run_short_read,
)
from ozmimic.dialogs.activity import POLL_ACTIVITY
from ozmimic.dialogs.idempotency import IdempotentRequest, check_key
from ozmimic.dialogs.runtime import DialogsRuntime, RuntimeDep
from ozmimic.dialogs.schemas import (
    DecisionIn,
    DecisionResult,
    DialogCreate,
    DialogDetail,
    DialogEndIn,
    DialogOut,
    DialogUpdate,
    HoldIn,
    LabelIn,
    NextAction,
    ObservationIn,
    ObservationResult,
    TurnOut,
    UnlabeledTurn,
)
from ozmimic.dialogs.service import DialogService
from ozmimic.errors import Unavailable

router = APIRouter(prefix="/api/v1/dialogs", tags=["dialogs"], route_class=UnitOfWorkRoute)

# Another replica's decision does not reach this process's waiters: look again this often.
CROSS_PROCESS_RECHECK_SECONDS = 1.0

RobotOrWizard = Annotated[Principal, Depends(RequireRole("robot", "wizard"))]
Robot = Annotated[Principal, Depends(RequireRole("robot"))]
Wizard = Annotated[Principal, Depends(RequireRole("wizard"))]
Reader = Annotated[Principal, Depends(RequireRole("robot", "wizard", "researcher"))]
Labeller = Annotated[Principal, Depends(RequireRole("wizard", "researcher"))]
IdempotencyKeyHeader = Annotated[
    str | None,
    Header(
        alias="Idempotency-Key",
        max_length=200,
        description="Retry with the same key to get the original answer, nothing stored twice",
    ),
]
DialogId = Annotated[int, Path(ge=1, le=2**31 - 1)]


def _idempotent(
    request: Request, principal: Principal, key: str | None, body: dict[str, Any]
) -> IdempotentRequest:
    # The scope's path, not request.url.path: building the URL object parses the Host header
    # and re-splits the URL, on every write of the turn loop.
    path: str = request.scope["path"]
    return IdempotentRequest(principal, check_key(key), request.method, path, body)


@router.post("", operation_id="createDialog", response_model=DialogOut, status_code=201)
@queued_writer
def create_dialog(
    body: DialogCreate,
    request: Request,
    response: Response,
    principal: RobotOrWizard,
    session: SessionDep,
    runtime: RuntimeDep,
    idempotency_key: IdempotencyKeyHeader = None,
) -> DialogOut:
    """Open a dialog; turn 1 becomes current (robot for itself, wizard for any robot)."""
    service = DialogService(session, runtime, principal)
    code, out = service.open(
        body, _idempotent(request, principal, idempotency_key, body.model_dump(mode="json"))
    )
    response.status_code = code
    return out


@router.get("", operation_id="listDialogs", response_model=list[DialogOut])
def list_dialogs(
    principal: Reader,
    session: ReadSessionDep,
    runtime: RuntimeDep,
    robot: Annotated[str | None, Query(max_length=128)] = None,
    status_filter: Annotated[Literal["open", "ended"] | None, Query(alias="status")] = None,
    limit: Annotated[int, Query(ge=1, le=1000)] = 100,
    offset: Annotated[int, Query(ge=0)] = 0,
) -> list[DialogOut]:
    """Dialogs, newest first (a robot token sees only its own)."""
    return DialogService(session, runtime, principal).list(robot, status_filter, limit, offset)


@router.get("/unlabeled", operation_id="listUnlabeledTurns", response_model=list[UnlabeledTurn])
def list_unlabeled_turns(
    principal: Labeller,
    session: ReadSessionDep,
    runtime: RuntimeDep,
    dialog_id: Annotated[int | None, Query(ge=1, le=2**31 - 1)] = None,
    limit: Annotated[int, Query(ge=1, le=1000)] = 200,
) -> list[UnlabeledTurn]:
    """The label queue: turns the policy decided (dagger β coin, autonomous) that nobody has
    labelled yet, of open dialogs and of dialogs ended in the last 24 h, oldest first, with
    the belief the policy decided from. Label them with `PUT …/turns/{turn}/label`; the next
    retrain reads the label (wizard, researcher)."""
    return DialogService(session, runtime, principal).unlabeled(dialog_id, limit)


@router.get("/{dialog_id}", operation_id="getDialog", response_model=DialogDetail)
def get_dialog(
    dialog_id: DialogId, principal: Reader, session: ReadSessionDep, runtime: RuntimeDep
) -> DialogDetail:
    """A dialog with every turn: acts, observations, belief, suggestion, label, timings."""
    return DialogService(session, runtime, principal).detail(dialog_id)


def _poll_once(runtime: DialogsRuntime, principal: Principal, dialog_id: int) -> NextAction | None:
    with runtime.read_sessionmaker() as session:
        return DialogService(session, runtime, principal).next_action(dialog_id)


@router.get(
    "/{dialog_id}/next-action",
    operation_id="getNextAction",
    response_model=NextAction,
    responses={204: {"description": "The current turn's act is not decided yet"}},
)
async def get_next_action(
    dialog_id: DialogId,
    principal: RobotOrWizard,
    runtime: RuntimeDep,
    wait: Annotated[float, Query(ge=0, le=60, description="Long-poll up to this many s")] = 0,
) -> Any:
    """The act to execute for the current turn; 204 while undecided (long-polls `wait` s)."""
    loop = asyncio.get_running_loop()
    deadline = loop.time() + min(wait, runtime.settings.max_wait_seconds)
    if principal.role == "robot":
        POLL_ACTIVITY.heard(runtime, dialog_id)  # throttled, written off this request
    while True:
        future = runtime.waiters.register(dialog_id)
        try:
            action = await run_short_read(runtime.engine, _poll_once, runtime, principal, dialog_id)
            if action is not None:
                return action
            remaining = deadline - loop.time()
            if remaining <= 0:
                return Response(status_code=status.HTTP_204_NO_CONTENT)
            with contextlib.suppress(TimeoutError):
                woken = await asyncio.wait_for(
                    asyncio.shield(future), min(remaining, CROSS_PROCESS_RECHECK_SECONDS)
                )
                # Access was checked by the poll above; the act comes with the wake-up.
                if isinstance(woken, NextAction):
                    return woken
                if woken is SHUTTING_DOWN:
                    raise Unavailable(
                        "the server is shutting down; poll again (nothing was decided)",
                        retry_after=1,
                    )
        finally:
            runtime.waiters.unregister(dialog_id, future)


@router.post(
    "/{dialog_id}/observations", operation_id="postObservation", response_model=ObservationResult
)
@queued_writer
def post_observation(
    dialog_id: DialogId,
    body: ObservationIn,
    request: Request,
    principal: Robot,
    session: SessionDep,
    runtime: RuntimeDep,
    idempotency_key: IdempotencyKeyHeader = None,
) -> ObservationResult:
    """Report o_t for the current turn t: computes b_t and makes t+1 current (robot)."""
    idempotent = _idempotent(request, principal, idempotency_key, body.model_dump(mode="json"))
    return DialogService(session, runtime, principal).observe(dialog_id, body, idempotent)


@router.post("/{dialog_id}/decisions", operation_id="postDecision", response_model=DecisionResult)
@queued_writer
def post_decision(
    dialog_id: DialogId,
    body: DecisionIn,
    request: Request,
    principal: Wizard,
    session: SessionDep,
    runtime: RuntimeDep,
    idempotency_key: IdempotencyKeyHeader = None,
) -> DecisionResult:
    """The wizard's act for the current turn: executed, or a label on a policy turn (wizard)."""
    idempotent = _idempotent(request, principal, idempotency_key, body.model_dump(mode="json"))
    return DialogService(session, runtime, principal).decide(dialog_id, body, idempotent)


@router.put("/{dialog_id}/turns/{turn}/label", operation_id="putTurnLabel", response_model=TurnOut)
def put_turn_label(
    dialog_id: DialogId,
    turn: Annotated[int, Path(ge=1, le=100_000)],
    body: LabelIn,
    principal: Labeller,
    session: SessionDep,
    runtime: RuntimeDep,
) -> TurnOut:
    """Set, change or remove the teacher label of any turn (wizard, researcher)."""
    return DialogService(session, runtime, principal).label(dialog_id, turn, body)


@router.patch("/{dialog_id}", operation_id="updateDialog", response_model=DialogOut)
def update_dialog(
    dialog_id: DialogId,
    body: DialogUpdate,
    principal: Wizard,
    session: SessionDep,
    runtime: RuntimeDep,
) -> DialogOut:
    """Switch mode or β; an undecided current turn is taken by the new mode at once
    (autonomous: the policy's act runs; supervised: proposed with a deadline), decided
    turns keep theirs (wizard)."""
    return DialogService(session, runtime, principal).update(dialog_id, body)


@router.post("/{dialog_id}/hold", operation_id="holdProposal", response_model=DialogOut)
@queued_writer
def hold_proposal(
    dialog_id: DialogId,
    body: HoldIn,
    principal: Wizard,
    session: SessionDep,
    runtime: RuntimeDep,
) -> DialogOut:
    """supervised: stop the clock of the current turn's proposal until a decision (wizard)."""
    return DialogService(session, runtime, principal).hold(dialog_id, body)


@router.post("/{dialog_id}/end", operation_id="endDialog", response_model=DialogOut)
@queued_writer
def end_dialog(
    dialog_id: DialogId,
    principal: RobotOrWizard,
    session: SessionDep,
    runtime: RuntimeDep,
    body: DialogEndIn | None = None,
) -> DialogOut:
    """End a dialog now; ending an ended dialog changes nothing (robot, wizard)."""
    reason = body.reason if body is not None else None
    return DialogService(session, runtime, principal).end(dialog_id, reason)
