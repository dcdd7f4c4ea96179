"""The FastAPI application factory."""

from __future__ import annotations

import asyncio
import gc
from collections.abc import AsyncIterator
from concurrent.futures import ThreadPoolExecutor
from contextlib import asynccontextmanager
from pathlib import Path
from typing import Any

import anyio.to_thread
from fastapi import FastAPI, Request
from fastapi.openapi.docs import get_swagger_ui_html
from fastapi.responses import FileResponse, HTMLResponse, JSONResponse
from pydantic import BaseModel

from ozmimic import __version__
from ozmimic.app.background import BackgroundServices
from ozmimic.app.error_handlers import install_error_handlers
from ozmimic.app.runtime import Runtime
from ozmimic.auth.deps import CurrentPrincipal
from ozmimic.auth.limiter import LoginRateLimiter
from ozmimic.auth.revocation import watch_for
from ozmimic.auth.router import router as auth_router
from ozmimic.bus.events import EventBus
from ozmimic.bus.waiters import DialogWaiters
from ozmimic.db.engine import is_sqlite, make_engine, make_sessionmaker
from ozmimic.db.migrate import project_root
from ozmimic.demo.router import router as demo_router
from ozmimic.dialogs.router import router as dialogs_router
from ozmimic.domain import load_domain
from ozmimic.domain_api.router import router as domain_router
from ozmimic.events.router import router as events_router
from ozmimic.ops.admission import AdmissionMiddleware
from ozmimic.ops.body_limit import BodySizeLimitMiddleware
from ozmimic.ops.middleware import ObservabilityMiddleware
from ozmimic.ops.openapi import document_api, served_openapi
from ozmimic.ops.router import router as ops_router
from ozmimic.ops.storage_errors import install_storage_error_handlers
from ozmimic.registry.cache import ActiveModelCache
from ozmimic.registry.router import router as models_router
from ozmimic.registry.service import ensure_handcrafted_model
from ozmimic.retraining.router import router as retraining_router
from ozmimic.review.router import router as review_router
from ozmimic.settings import Settings, get_settings


class Health(BaseModel):
    status: str
    version: str


def static_root(settings: Settings) -> Path:
    return (
        Path(settings.static_dir) if settings.static_dir else project_root() / "frontend" / "dist"
    )


def build_runtime(settings: Settings) -> Runtime:
    engine = make_engine(settings.database_url, background_checkpoints=True)
    domain = load_domain(settings.domain)
    return Runtime(
        settings=settings,
        domain=domain,
        engine=engine,
        sessionmaker=make_sessionmaker(engine),
        read_sessionmaker=make_sessionmaker(engine, readonly=True),
        models=ActiveModelCache(domain),
        bus=EventBus(settings.event_buffer),
        waiters=DialogWaiters(),
        login_limiter=LoginRateLimiter(settings.login_max_failures, settings.login_window_seconds),
        revocations=watch_for(settings.database_url),
    )


def create_app(settings: Settings | None = None) -> FastAPI:
    settings = settings or get_settings()

    @asynccontextmanager
    async def lifespan(app: FastAPI) -> AsyncIterator[None]:
        runtime = build_runtime(settings)
        loop = asyncio.get_running_loop()
        runtime.bus.bind(loop)
        runtime.waiters.bind(loop)
        # Sync endpoints and sessions run in anyio's threadpool; SQLite writers queue there
        # on the writer gate, and must not use up the threads that reads need.
        anyio.to_thread.current_default_thread_limiter().total_tokens = settings.worker_threads
        with runtime.sessionmaker.begin() as session:
            ensure_handcrafted_model(session, runtime.domain)
        # Load the active model now: the first turns must not pay for it (while queued
        # writers wait on the SQLite lock that the loading request holds).
        with runtime.read_sessionmaker() as session:
            runtime.models.get(session)
        app.state.runtime = runtime
        app.state.settings = settings
        app.state.sessionmaker = runtime.sessionmaker
        app.state.writer_executor = (
            ThreadPoolExecutor(max_workers=1, thread_name_prefix="ozmimic-sqlite-writer")
            if is_sqlite(runtime.engine)
            else None
        )
        app.state.login_limiter = runtime.login_limiter
        # Event relay (PostgreSQL), active-model watcher, retrain scheduler: all in threads
        # or a child process, never on this event loop.
        app.state.background = BackgroundServices(runtime, scheduler=settings.scheduler).start()
        # Everything loaded so far (numpy, scikit-learn, pgmpy, the model) lives as long as
        # the process: keep it out of the collector's full passes, which would pause turns.
        gc.freeze()
        try:
            yield
        finally:
            app.state.background.stop()
            if app.state.writer_executor is not None:
                app.state.writer_executor.shutdown(wait=True)
            runtime.engine.dispose()

    app = FastAPI(
        title="ozmimic",
        version=__version__,
        summary="A Wizard-of-Oz console that learns the wizard's dialog policy.",
        lifespan=lifespan,
        # Served below behind authentication: only /health and the login answer unnamed.
        openapi_url=None,
        docs_url=None,
        redoc_url=None,
    )
    install_error_handlers(app)
    install_storage_error_handlers(app)
    document_api(app)
    app.add_middleware(
        BodySizeLimitMiddleware,
        max_bytes=settings.max_body_bytes,
        upload_prefixes=("/api/v1/review/import/",),
        upload_max_bytes=settings.import_max_bytes,
    )
    # Before the size limit and everything else: an overloaded process answers at once.
    app.add_middleware(
        AdmissionMiddleware,
        max_in_flight=settings.max_in_flight,
        wait_seconds=settings.admission_wait_seconds,
        retry_after_seconds=settings.overload_retry_after_seconds,
    )
    # Outermost: request id, access log and metrics also cover 413s and overload 503s.
    app.add_middleware(ObservabilityMiddleware)

    @app.get("/health", operation_id="getHealth", response_model=Health, tags=["operations"])
    def health() -> Health:
        """Liveness; the only API route that needs no credentials."""
        return Health(status="ok", version=__version__)

    @app.get("/openapi.json", include_in_schema=False)
    async def openapi_schema(_: CurrentPrincipal, request: Request) -> JSONResponse:
        # With the acts of the domain this server loaded (OZMIMIC_DOMAIN) as enums.
        return JSONResponse(served_openapi(app, request.app.state.runtime.domain))

    @app.get("/docs", include_in_schema=False)
    async def api_docs(_: CurrentPrincipal) -> HTMLResponse:
        return get_swagger_ui_html(openapi_url="/openapi.json", title="ozmimic API")

    # The turn loop's router first: a request is matched against the routes in this order,
    # and robots send most of the requests.
    for router in (
        dialogs_router,
        ops_router,
        auth_router,
        domain_router,
        models_router,
        retraining_router,
        events_router,
        review_router,
        demo_router,
    ):
        app.include_router(router)
    _mount_console(app, static_root(settings))
    return app


def _mount_console(app: FastAPI, root: Path) -> None:
    """Serve the built console with an SPA fallback: unknown non-API paths get index.html."""
    resolved_root = root.resolve()

    @app.get("/{path:path}", include_in_schema=False)
    def console(path: str, request: Request) -> Any:
        if path.startswith("api/") or path == "api":
            return JSONResponse(
                {
                    "error": "not_found",
                    "message": f"no API route {request.url.path}",
                    "field": None,
                    "detail": "not found",
                },
                status_code=404,
            )
        candidate = (resolved_root / path).resolve()
        if path and candidate.is_file() and candidate.is_relative_to(resolved_root):
            return FileResponse(candidate)
        index = resolved_root / "index.html"
        if index.is_file():
            return FileResponse(index, headers={"Cache-Control": "no-cache"})
        return JSONResponse(
            {
                "error": "not_found",
                "message": "the console is not built (make frontend)",
                "field": None,
                "detail": "not found",
            },
            status_code=404,
        )
