"""What the live event stream needs from the process: the part of the runtime it uses.

The process's `ozmimic.app.runtime.Runtime` provides it (mypy checks that in
`ozmimic.app.runtime`); this package never imports the app, so the app may import it.
"""

from __future__ import annotations

from typing import Annotated, Protocol

from fastapi import Depends

from ozmimic.bus.events import EventBus
from ozmimic.db.session import process_runtime


class EventsRuntime(Protocol):
    """Read-only: the process builds these once, in the app's lifespan."""

    @property
    def bus(self) -> EventBus: ...


RuntimeDep = Annotated[EventsRuntime, Depends(process_runtime)]
