"""/api/v1/demo/visitors: start a simulated visitor on a simulated robot from the console."""

from __future__ import annotations

from typing import Annotated

from fastapi import APIRouter, Path, Request, status

from ozmimic.auth.deps import People
from ozmimic.db.session import SessionDep, UnitOfWorkRoute
from ozmimic.demo.runtime import RuntimeDep
from ozmimic.demo.schemas import DemoVisitorCreate, DemoVisitorOut
from ozmimic.demo.service import DemoRobot, DemoVisitors
from ozmimic.errors import NotFound

router = APIRouter(prefix="/api/v1/demo", tags=["demo"], route_class=UnitOfWorkRoute)

# Demo ids are secrets.token_hex(4); anything else is a malformed id, not an unknown one.
DemoId = Annotated[str, Path(pattern="^[0-9a-f]{8}$", description="A demo visitor's id")]


def _visitors(request: Request, runtime: RuntimeDep) -> DemoVisitors:
    # One registry per app, made on first use so the app factory needs no change for it.
    visitors: DemoVisitors | None = getattr(request.app.state, "demo_visitors", None)
    if visitors is None:
        visitors = DemoVisitors(runtime.sessionmaker)
        request.app.state.demo_visitors = visitors
    return visitors


def _found(demo: DemoRobot | None, demo_id: str) -> DemoRobot:
    if demo is None:
        raise NotFound(f"no demo visitor {demo_id!r} in this server process", field="demo_id")
    return demo


@router.post(
    "/visitors",
    operation_id="startDemoVisitor",
    response_model=DemoVisitorOut,
    status_code=status.HTTP_202_ACCEPTED,
)
def start_demo_visitor(
    body: DemoVisitorCreate,
    request: Request,
    principal: People,
    session: SessionDep,
    runtime: RuntimeDep,
) -> DemoVisitorOut:
    """Start a simulated robot + visitor (wizard, researcher).

    The robot talks to this server's own REST API with a robot token made for it (revoked
    when the demo ends), so the console sees exactly what a real robot causes. Its dialog
    opens right after this answer: poll `GET /api/v1/demo/visitors/{id}` for `dialog_id`.

    `user_type: "model"` is the teaching mode (paper, section 4 step 3): the visitor is
    sampled from the active version's θ, and the wizard's decisions on its dialog join the
    teacher dataset, tagged `teaching` so that EM and every evaluation leave them out.
    """
    base_url = str(request.base_url).rstrip("/")
    demo = _visitors(request, runtime).start(
        session, base_url, body, principal.label, runtime.domain
    )
    return demo.out()


@router.get("/visitors", operation_id="listDemoVisitors", response_model=list[DemoVisitorOut])
def list_demo_visitors(request: Request, _: People, runtime: RuntimeDep) -> list[DemoVisitorOut]:
    """The demo robots this server process started (wizard, researcher)."""
    return [d.out() for d in _visitors(request, runtime).list()]


@router.get("/visitors/{demo_id}", operation_id="getDemoVisitor", response_model=DemoVisitorOut)
def get_demo_visitor(
    demo_id: DemoId, request: Request, _: People, runtime: RuntimeDep
) -> DemoVisitorOut:
    """One demo robot: its dialog, status and turns so far (wizard, researcher)."""
    return _found(_visitors(request, runtime).get(demo_id), demo_id).out()


@router.delete("/visitors/{demo_id}", operation_id="stopDemoVisitor", response_model=DemoVisitorOut)
def stop_demo_visitor(
    demo_id: DemoId, request: Request, _: People, runtime: RuntimeDep
) -> DemoVisitorOut:
    """Stop a demo robot; its dialog stays as it is (wizard, researcher)."""
    return _found(_visitors(request, runtime).stop(demo_id), demo_id).out()
