"""POST /api/v1/models/retrain: a retrain on demand (the model registry lists the result).

The route shares the registry's prefix and tag; it lives here because the retrain is this
package's (lock, window, gate, one-transaction store), and the registry must not depend on it.
"""

from __future__ import annotations

from fastapi import APIRouter, Request
from starlette.concurrency import run_in_threadpool

from ozmimic.auth.deps import Admins
from ozmimic.db.session import UnitOfWorkRoute
from ozmimic.errors import Conflict
from ozmimic.registry import service as registry
from ozmimic.registry.schemas import RetrainRequest, RetrainResponse
from ozmimic.retraining.job import RetrainJob, RetrainOutcome
from ozmimic.retraining.runtime import RetrainingRuntime, RuntimeDep

router = APIRouter(prefix="/api/v1/models", tags=["models"], route_class=UnitOfWorkRoute)


@router.post("/retrain", operation_id="retrainModel", response_model=RetrainResponse)
async def retrain_model(
    principal: Admins, runtime: RuntimeDep, request: Request, body: RetrainRequest | None = None
) -> RetrainResponse:
    """EM + policy on the last H ended dialogs, gated on held-out teacher data; returns once
    stored (and, if it passed the gate, active). 409 when busy or short of data (admin)."""
    body = body or RetrainRequest()
    executor = request.app.state.background.executor
    job = RetrainJob(
        trigger=f"api:{principal.label}",
        actor=principal.label,
        horizon=body.horizon,
        learn_model=body.learn_model,
        activate=body.activate,
    )
    # The retrain runs in the retrain process (or a worker thread), never on this loop.
    outcome = await run_in_threadpool(executor.run, job)
    return await run_in_threadpool(retrain_response, runtime, outcome)


def retrain_response(runtime: RetrainingRuntime, outcome: RetrainOutcome) -> RetrainResponse:
    """A finished retrain as the API answers it; one that stored nothing is a 409 naming why."""
    if outcome.version_id is None:
        raise Conflict(outcome.reason, status=outcome.status)
    with runtime.read_sessionmaker() as session:
        info = registry.describe_version(session, outcome.version_id)
    return RetrainResponse(
        version=info,
        activated=outcome.status == "activated",
        seconds=outcome.seconds,
        reason=outcome.reason,
    )
