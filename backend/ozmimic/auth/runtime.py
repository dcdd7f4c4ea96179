"""What authentication needs from the process: the part of the runtime it uses.

The process's `ozmimic.app.runtime.Runtime` provides it (mypy checks that in
`ozmimic.app.runtime`); this package never imports the app, so the app may import it.
"""

from __future__ import annotations

from typing import Annotated, Protocol

from fastapi import Depends
from sqlalchemy import orm
from sqlalchemy.orm import Session

from ozmimic.auth.revocation import RevocationWatch
from ozmimic.db.session import process_runtime
from ozmimic.settings import Settings


class AuthRuntime(Protocol):
    """Read-only: the process builds these once, in the app's lifespan."""

    @property
    def settings(self) -> Settings: ...

    @property
    def sessionmaker(self) -> orm.sessionmaker[Session]: ...

    @property
    def read_sessionmaker(self) -> orm.sessionmaker[Session]: ...

    @property
    def revocations(self) -> RevocationWatch: ...


RuntimeDep = Annotated[AuthRuntime, Depends(process_runtime)]
