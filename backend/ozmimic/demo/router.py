"""/api/v1/demo/visitors: start a simulated visitor on a simulated robot from the console."""

from __future__ import annotations

from fastapi import APIRouter, Request
from starlette.concurrency import run_in_threadpool

from ozmimic.auth.deps import People
from ozmimic.demo.schemas import DemoVisitorCreate, DemoVisitorOut
from ozmimic.demo.service import DemoVisitors
from ozmimic.errors import NotFound
from ozmimic.runtime import RuntimeDep

router = APIRouter(prefix="/api/v1/demo", tags=["demo"])


def _visitors(request: Request, runtime: RuntimeDep) -> DemoVisitors:
    # One registry per app, made on first use so the app factory needs no change for it.
    visitors: DemoVisitors | None = getattr(request.app.state, "demo_visitors", None)
    if visitors is None:
        visitors = DemoVisitors(runtime.sessionmaker)
        request.app.state.demo_visitors = visitors
    return visitors


@router.post(
    "/visitors", operation_id="startDemoVisitor", response_model=DemoVisitorOut, status_code=201
)
async def start_demo_visitor(
    body: DemoVisitorCreate, request: Request, principal: People, runtime: RuntimeDep
) -> DemoVisitorOut:
    """Start a simulated robot + visitor; returns once its dialog is open (wizard, researcher).

    The robot talks to this server's own REST API with a robot token made for it (revoked
    when the demo ends), so the console sees exactly what a real robot would cause.
    """
    visitors = _visitors(request, runtime)
    base_url = str(request.base_url).rstrip("/")
    demo = await run_in_threadpool(visitors.start, base_url, body, principal.label)
    return demo.out()


@router.get("/visitors", operation_id="listDemoVisitors", response_model=list[DemoVisitorOut])
def list_demo_visitors(
    request: Request, _: People, runtime: RuntimeDep
) -> list[DemoVisitorOut]:
    """The demo robots this server process started (wizard, researcher)."""
    return [d.out() for d in _visitors(request, runtime).list()]


@router.delete(
    "/visitors/{dialog_id}", operation_id="stopDemoVisitor", response_model=DemoVisitorOut
)
def stop_demo_visitor(
    dialog_id: int, request: Request, _: People, runtime: RuntimeDep
) -> DemoVisitorOut:
    """Stop a demo robot; its dialog stays as it is (wizard, researcher)."""
    demo = _visitors(request, runtime).stop(dialog_id)
    if demo is None:
        raise NotFound(f"no demo visitor on dialog {dialog_id}", field="dialog_id")
    return demo.out()
