"""Every error becomes JSON with a readable message naming the field; never a bare 500."""

from __future__ import annotations

import logging
from typing import Any

from fastapi import FastAPI, Request
from fastapi.exceptions import RequestValidationError
from fastapi.responses import JSONResponse
from sqlalchemy.exc import DBAPIError, IntegrityError, OperationalError
from starlette.exceptions import HTTPException as StarletteHTTPException

from ozmimic.errors import ServiceError

log = logging.getLogger("ozmimic.errors")
LOCATIONS = {"body", "query", "path", "header", "cookie"}


def _field_of(loc: tuple[Any, ...] | list[Any]) -> str:
    parts = [str(p) for p in loc]
    if parts and parts[0] in LOCATIONS:
        parts = parts[1:]
    # pydantic puts the union member tried into the location ("str", "list[...]"): drop it.
    cleaned = [
        p
        for p in parts
        if not any(ch in p for ch in "[]") and p not in {"str", "float", "bool", "int", "dict"}
    ]
    return ".".join(cleaned) or (str(loc[0]) if loc else "body")


def _body(code: str, message: str, field: str | None, **extra: Any) -> dict[str, Any]:
    return {"error": code, "message": message, "field": field, "detail": message, **extra}


async def _service_error(_: Request, error: Exception) -> JSONResponse:
    assert isinstance(error, ServiceError)
    headers = {}
    if "retry_after" in error.extra:
        headers["Retry-After"] = str(error.extra["retry_after"])
    elif error.status_code == 503:
        headers["Retry-After"] = "1"  # every 503 says when to come back (/openapi.json)
    return JSONResponse(error.to_body(), status_code=error.status_code, headers=headers)


async def _validation_error(_: Request, error: Exception) -> JSONResponse:
    assert isinstance(error, RequestValidationError)
    problems = []
    seen: set[str] = set()
    for item in error.errors():
        field = _field_of(item.get("loc", ()))
        text = f"{field}: {str(item.get('msg', 'invalid')).removeprefix('Value error, ')}"
        if text in seen:
            continue
        seen.add(text)
        problems.append({"field": field, "message": text, "type": item.get("type", "")})
    # A union reports every member it tried; the deepest location is the one that matters.
    problems = [
        p for p in problems if not any(q["field"].startswith(p["field"] + ".") for q in problems)
    ]
    message = "; ".join(p["message"] for p in problems) or "invalid request"
    first = problems[0]["field"] if problems else None
    return JSONResponse(_body("validation_error", message, first, errors=problems), status_code=422)


async def _http_error(_: Request, error: Exception) -> JSONResponse:
    assert isinstance(error, StarletteHTTPException)
    message = str(error.detail)
    return JSONResponse(
        _body("http_error", message, None),
        status_code=error.status_code,
        headers=getattr(error, "headers", None),
    )


async def _integrity_error(_: Request, error: Exception) -> JSONResponse:
    log.warning("integrity error: %s", error)
    return JSONResponse(
        _body("conflict", "a concurrent request changed the same data; retry", None),
        status_code=409,
    )


async def _database_error(request: Request, error: Exception) -> JSONResponse:
    log.error("database error on %s: %s", request.url.path, error)
    return JSONResponse(
        _body("database_unavailable", "the database is unavailable; retry shortly", None),
        status_code=503,
        headers={"Retry-After": "1"},
    )


async def _unexpected(request: Request, error: Exception) -> JSONResponse:
    request_id = getattr(request.state, "request_id", None) or request.scope.get("state", {}).get(
        "request_id"
    )
    log.exception("unhandled error on %s (request %s)", request.url.path, request_id)
    return JSONResponse(
        _body("internal_error", f"internal error (request id {request_id})", None),
        status_code=500,
    )


def install_error_handlers(app: FastAPI) -> None:
    app.add_exception_handler(ServiceError, _service_error)
    app.add_exception_handler(RequestValidationError, _validation_error)
    app.add_exception_handler(StarletteHTTPException, _http_error)
    app.add_exception_handler(IntegrityError, _integrity_error)
    app.add_exception_handler(OperationalError, _database_error)
    app.add_exception_handler(DBAPIError, _database_error)
    app.add_exception_handler(Exception, _unexpected)
