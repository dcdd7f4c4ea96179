"""/api/v1/events: the live event stream (Server-Sent Events) for consoles."""

from __future__ import annotations

import json
from collections.abc import AsyncIterator
from typing import Annotated, Any

from fastapi import APIRouter, Header, Query, Request
from sse_starlette import EventSourceResponse

from ozmimic.auth.deps import People
from ozmimic.events.runtime import RuntimeDep
from ozmimic.events.schemas import LiveEventOut

router = APIRouter(prefix="/api/v1", tags=["events"])


@router.get(
    "/events",
    operation_id="streamEvents",
    response_class=EventSourceResponse,
    responses={
        200: {
            "model": LiveEventOut,
            "description": "SSE stream: each message's `data` is one LiveEventOut (JSON)",
        }
    },
)
async def stream_events(
    request: Request,
    _: People,
    runtime: RuntimeDep,
    dialog_id: Annotated[int | None, Query(ge=1, le=2**31 - 1)] = None,
    robot: Annotated[str | None, Query(max_length=128)] = None,
    last_event_id: Annotated[str | None, Header(alias="Last-Event-ID", max_length=64)] = None,
) -> EventSourceResponse:
    """Events as `data:` JSON with `id:`; reconnect with Last-Event-ID (wizard, researcher)."""
    last_event_id = last_event_id or request.query_params.get("last_event_id")

    async def stream() -> AsyncIterator[dict[str, Any]]:
        async for event in runtime.bus.subscribe(dialog_id, robot, last_event_id):
            # No `event:` name: EventSource.onmessage gets all; the type is in the JSON.
            yield {"id": event.id, "data": json.dumps(event.to_json())}

    return EventSourceResponse(stream(), ping=15)
