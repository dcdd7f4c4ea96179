"""The uvicorn server `ozmimic serve` runs: a stop does not wait for parked long-polls.

uvicorn's shutdown closes the listening socket, then waits for every request in progress.
A robot's long-poll parks for up to `OZMIMIC_MAX_WAIT_SECONDS` (30 s by default), so a
restart (a deploy, Ctrl+C under `make run`) waited that long for robots that had nothing
to be told. Here the dialog waiters are closed first: each parked long-poll answers 503
with `Retry-After` at once (nothing was decided; the robot polls again, the next server
or replica answers), and the process stops in about a second. Live event streams end on
their own (sse-starlette watches for the same signal).
"""

from __future__ import annotations

import socket

import uvicorn
from fastapi import FastAPI


class Server(uvicorn.Server):
    def __init__(self, config: uvicorn.Config, app: FastAPI) -> None:
        super().__init__(config)
        self.app = app

    async def shutdown(self, sockets: list[socket.socket] | None = None) -> None:
        runtime = getattr(self.app.state, "runtime", None)
        if runtime is not None:  # None: stopped before the lifespan built it
            runtime.waiters.close()
        await super().shutdown(sockets)
