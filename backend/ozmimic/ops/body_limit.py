"""ASGI middleware: the request-body size limit (413)."""

from __future__ import annotations

import json
from typing import Any

from starlette.types import ASGIApp, Message, Receive, Scope, Send


class _BodyTooLarge(Exception):
    pass


def _json_message(status: int, body: dict[str, Any]) -> tuple[Message, Message]:
    payload = json.dumps(body).encode()
    start: Message = {
        "type": "http.response.start",
        "status": status,
        "headers": [
            (b"content-type", b"application/json"),
            (b"content-length", str(len(payload)).encode()),
        ],
    }
    return start, {"type": "http.response.body", "body": payload}


class BodySizeLimitMiddleware:
    """Refuse request bodies over ``max_bytes`` with 413, whether or not Content-Length is sent."""

    def __init__(
        self,
        app: ASGIApp,
        max_bytes: int,
        upload_prefixes: tuple[str, ...] = (),
        upload_max_bytes: int | None = None,
    ) -> None:
        self.app = app
        self.default_max_bytes = max_bytes
        # File uploads (the workbench's imports) may be larger than any JSON body.
        self.upload_prefixes = upload_prefixes
        self.upload_max_bytes = upload_max_bytes or max_bytes

    def _too_large(self, limit: int) -> dict[str, Any]:
        message = f"request body is larger than {limit} bytes"
        return {"error": "payload_too_large", "message": message, "field": None, "detail": message}

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] != "http":
            await self.app(scope, receive, send)
            return
        path = scope.get("path", "")
        limit = (
            self.upload_max_bytes
            if any(path.startswith(p) for p in self.upload_prefixes)
            else self.default_max_bytes
        )
        for name, value in scope.get("headers", []):
            if name == b"content-length":
                try:
                    declared = int(value)
                except ValueError:
                    declared = 0
                if declared > limit:
                    for message in _json_message(413, self._too_large(limit)):
                        await send(message)
                    return
        received = 0
        started = False

        async def limited_receive() -> Message:
            nonlocal received
            message = await receive()
            if message["type"] == "http.request":
                received += len(message.get("body", b""))
                if received > limit:
                    raise _BodyTooLarge
            return message

        async def tracking_send(message: Message) -> None:
            nonlocal started
            if message["type"] == "http.response.start":
                started = True
            await send(message)

        try:
            await self.app(scope, limited_receive, tracking_send)
        except _BodyTooLarge:
            if not started:
                for message in _json_message(413, self._too_large(limit)):
                    await send(message)
