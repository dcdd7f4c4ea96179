"""Database failures as clear, retryable answers: a full or read-only disk is 507, a busy
or unreachable database 503. Nothing half-written is ever acknowledged: the request's
transaction rolled back before these handlers run."""

from __future__ import annotations

import logging

from fastapi import FastAPI, Request
from fastapi.responses import JSONResponse
from sqlalchemy.exc import DBAPIError

log = logging.getLogger("ozmimic.errors")

# SQLite and PostgreSQL phrasings of "cannot write", lower-cased.
_STORAGE_FULL = (
    "database or disk is full",
    "no space left on device",
    "disk full",
    "file too large",
    "disk i/o error",
    "attempt to write a readonly database",
    "read-only file system",
)
_PG_DISK_FULL = "53100"


def _storage_problem(error: DBAPIError) -> bool:
    if getattr(error.orig, "sqlstate", None) == _PG_DISK_FULL:
        return True
    text = str(error.orig or error).lower()
    return any(phrase in text for phrase in _STORAGE_FULL)


def _body(code: str, message: str) -> dict[str, object]:
    return {"error": code, "message": message, "field": None, "detail": message}


async def _database_error(request: Request, error: Exception) -> JSONResponse:
    assert isinstance(error, DBAPIError)
    if _storage_problem(error):
        log.error("storage full or read-only on %s: %s", request.url.path, error.orig)
        message = (
            "the database cannot write (disk full or read-only); nothing was stored — "
            "free space or fix permissions, then retry"
        )
        return JSONResponse(
            _body("insufficient_storage", message), status_code=507, headers={"Retry-After": "30"}
        )
    log.error("database error on %s: %s", request.url.path, error)
    return JSONResponse(
        _body("database_unavailable", "the database is unavailable; retry shortly"),
        status_code=503,
        headers={"Retry-After": "1"},
    )


async def _busy(request: Request, error: Exception) -> JSONResponse:
    # A writer waited too long for SQLite's write lock (or a pool slot): busy, not broken.
    log.warning("timed out on %s: %s", request.url.path, error)
    return JSONResponse(
        _body("database_busy", "the database is busy; nothing was stored, retry shortly"),
        status_code=503,
        headers={"Retry-After": "1"},
    )


async def _out_of_range(request: Request, error: Exception) -> JSONResponse:
    # A number the database cannot hold (SQLite: 64-bit, PostgreSQL: the column's type)
    # is bad input, not a server fault.
    log.info("out-of-range value on %s: %s", request.url.path, error)
    message = "a number in the request is out of range"
    return JSONResponse({**_body("validation_error", message), "errors": []}, status_code=422)


def install_storage_error_handlers(app: FastAPI) -> None:
    """Refine the generic handlers: call after ``install_error_handlers``."""
    from sqlalchemy.exc import DataError, OperationalError
    from sqlalchemy.exc import TimeoutError as PoolTimeout

    app.add_exception_handler(DataError, _out_of_range)
    app.add_exception_handler(OverflowError, _out_of_range)
    app.add_exception_handler(OperationalError, _database_error)
    app.add_exception_handler(DBAPIError, _database_error)
    app.add_exception_handler(PoolTimeout, _busy)
    app.add_exception_handler(TimeoutError, _busy)
