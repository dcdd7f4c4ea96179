"""A real uvicorn server (in a thread, on loopback) whose app has the demo router mounted.

Until the app factory mounts `ozmimic.demo.router` itself, this adds it (before the
console's catch-all route); once mounted there, it is used as is.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path

import httpx
import uvicorn
from fastapi import FastAPI
from tests.fixtures.database import fresh_database
from tests.fixtures.live_server import free_port
from tests.fixtures.seeding import ADMIN_PASSWORD, Credentials, seed_accounts

from ozmimic.app import create_app
from ozmimic.app.server import Server
from ozmimic.demo import router as demo_router
from ozmimic.settings import Settings

DEMO_PATH = "/api/v1/demo/visitors"
# Generous: on a busy 2-core machine the app's lifespan (imports, migrations) takes a while.
START_TIMEOUT_SECONDS = 90.0


def _healthy(url: str) -> bool:
    try:
        return httpx.get(f"{url}/health", timeout=1).status_code == 200
    except httpx.HTTPError:
        return False


def app_with_demo(settings: Settings) -> FastAPI:
    app = create_app(settings)
    if DEMO_PATH not in {getattr(r, "path", "") for r in app.router.routes}:
        app.include_router(demo_router)
        catch_all = [r for r in app.router.routes if getattr(r, "path", "") == "/{path:path}"]
        for route in catch_all:
            app.router.routes.remove(route)
            app.router.routes.append(route)
    return app


@dataclass
class DemoServer:
    url: str
    credentials: Credentials


@contextmanager
def demo_server(tmp_path: Path) -> Iterator[DemoServer]:
    with fresh_database("sqlite", tmp_path) as database_url:
        credentials = seed_accounts(database_url)
        settings = Settings(
            env="test",
            database_url=database_url,
            admin_password=ADMIN_PASSWORD,
            secret_key="demo-server-secret-0123456789",
        )
        port = free_port()
        # The project's server answers demo robots still long-polling at once when it
        # stops; the graceful timeout is a backstop for anything else left running.
        app = app_with_demo(settings)
        config = uvicorn.Config(
            app,
            host="127.0.0.1",
            port=port,
            log_level="warning",
            timeout_graceful_shutdown=1,
        )
        server = Server(config, app)
        thread = threading.Thread(target=server.run, daemon=True)
        thread.start()
        url = f"http://127.0.0.1:{port}"
        deadline = time.monotonic() + START_TIMEOUT_SECONDS
        while not _healthy(url):
            if not thread.is_alive() or time.monotonic() > deadline:
                server.should_exit = True
                raise RuntimeError(f"the demo server on {url} did not start")
            time.sleep(0.05)
        try:
            yield DemoServer(url, credentials)
        finally:
            server.should_exit = True
            thread.join(15)
