"""What the operations endpoints need from the process: the part of the runtime it uses.

The process's `ozmimic.app.runtime.Runtime` provides it (mypy checks that in
`ozmimic.app.runtime`); this package never imports the app, so the app may import it.
"""

from __future__ import annotations

from typing import Annotated, Protocol

from fastapi import Depends
from sqlalchemy import orm
from sqlalchemy.orm import Session

from ozmimic.db.session import process_runtime
from ozmimic.registry.cache import ActiveModelCache


class OpsRuntime(Protocol):
    """Read-only: the process builds these once, in the app's lifespan."""

    @property
    def read_sessionmaker(self) -> orm.sessionmaker[Session]: ...

    @property
    def models(self) -> ActiveModelCache: ...


RuntimeDep = Annotated[OpsRuntime, Depends(process_runtime)]
