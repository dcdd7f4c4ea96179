"""What the demo visitors need from the process: the part of the runtime it uses.

The process's `ozmimic.app.runtime.Runtime` provides it (mypy checks that in
`ozmimic.app.runtime`); this package never imports the app, so the app may import it.
"""

from __future__ import annotations

from typing import Annotated, Protocol

from fastapi import Depends, Request
from sqlalchemy import orm
from sqlalchemy.orm import Session

from ozmimic.domain import Domain


class DemoRuntime(Protocol):
    """Read-only: the process builds these once, in the app's lifespan."""

    @property
    def domain(self) -> Domain: ...

    @property
    def sessionmaker(self) -> orm.sessionmaker[Session]: ...


async def get_runtime(request: Request) -> DemoRuntime:
    runtime: DemoRuntime = request.app.state.runtime
    return runtime


RuntimeDep = Annotated[DemoRuntime, Depends(get_runtime)]
