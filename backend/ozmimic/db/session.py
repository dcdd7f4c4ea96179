"""The request's unit of work: commit on success, roll back on error, nothing else commits."""

from __future__ import annotations

import asyncio
import contextlib
import functools
from collections.abc import AsyncIterator, Callable
from concurrent.futures import ThreadPoolExecutor
from typing import Annotated, Any, TypeVar

import anyio
from fastapi import Depends, Request
from fastapi.routing import APIRoute
from sqlalchemy import Engine, event
from sqlalchemy.orm import Session
from starlette.concurrency import run_in_threadpool

from ozmimic.db.engine import (
    SqliteWriterGate,
    WriterBusy,
    is_sqlite,
    writes_without_waiting,
)

T = TypeVar("T")

_ON_COMMIT = "ozmimic_on_commit"
_REQUEST_UNIT = "ozmimic_request_unit_of_work"
_WRITER = "ozmimic_writer_executor"
_QUEUED = "ozmimic_queued_writer"


def on_commit(session: Session, callback: Callable[[], object]) -> None:
    """Run ``callback`` once the session's transaction has committed (never on rollback).

    Events and long-poll wake-ups go through here so nobody hears of a turn that was not stored.
    """
    session.info.setdefault(_ON_COMMIT, []).append(callback)


@event.listens_for(Session, "after_commit")
def _run_commit_callbacks(session: Session) -> None:
    callbacks = session.info.pop(_ON_COMMIT, [])
    for callback in callbacks:
        callback()


@event.listens_for(Session, "after_rollback")
def _drop_commit_callbacks(session: Session) -> None:
    session.info.pop(_ON_COMMIT, None)


def _commit(session: Session) -> None:
    try:
        session.commit()
    except BaseException:
        session.rollback()
        raise
    finally:
        session.close()


def _rollback(session: Session) -> None:
    try:
        session.rollback()
    finally:
        session.close()


async def process_runtime(request: Request) -> Any:
    """The runtime the app's lifespan built. Each area types it as its own Protocol
    (``RuntimeDep = Annotated[AreaRuntime, Depends(process_runtime)]``), so no area
    imports the app that assembles them."""
    return request.app.state.runtime


async def get_session(request: Request) -> AsyncIterator[Session]:
    """The request's session, committed before the response is sent.

    Sync endpoints on a ``UnitOfWorkRoute`` commit in their own worker thread; whatever is
    still open here (async endpoints, other routes) is committed in the threadpool.
    """
    session: Session = request.app.state.sessionmaker()
    session.info[_REQUEST_UNIT] = True
    session.info[_WRITER] = getattr(request.app.state, "writer_executor", None)
    try:
        yield session
    except BaseException:
        # Shielded: a client that disconnects must not leave a transaction open.
        await asyncio.shield(run_in_threadpool(_rollback, session))
        raise
    if session.in_transaction():
        await asyncio.shield(run_in_threadpool(_commit, session))
    else:
        session.close()  # committed already: no connection left to return


def _request_session(kwargs: dict[str, Any]) -> Session | None:
    """The endpoint's ``SessionDep`` among its arguments (not a ``ReadSessionDep``)."""
    return next(
        (v for v in kwargs.values() if isinstance(v, Session) and v.info.get(_REQUEST_UNIT)),
        None,
    )


class UnitOfWorkRoute(APIRoute):
    """Sync endpoints commit the request's session in the thread that did the work.

    The write transaction (on SQLite, the writer gate) then ends without another trip
    through the event loop and the threadpool; under load that trip, taken while holding
    the write lock, was most of each turn's latency. A failure still rolls back in
    ``get_session``, and the commit still happens before the response is sent.
    """

    def __init__(self, path: str, endpoint: Callable[..., Any], **kwargs: Any) -> None:
        if not asyncio.iscoroutinefunction(endpoint):
            queued = getattr(endpoint, _QUEUED, False)
            endpoint = _queued(endpoint) if queued else _committing(endpoint)
        super().__init__(path, endpoint, **kwargs)


def queued_writer(endpoint: Callable[..., Any]) -> Callable[..., Any]:
    """Mark a short, hot write endpoint (the turn loop) to run on the event loop on SQLite.

    A turn's write is about a millisecond of CPU, and SQLite with WAL and
    ``synchronous=NORMAL`` commits without waiting for the disk. Handing it to a thread
    cost more than the work: the hop itself, and then the GIL, which the thread had to win
    back from the event loop after every SQLite call. So on SQLite such a request runs
    right here when the write lock is free; when another write of this process holds it,
    the request waits for it without blocking the loop; when another process holds
    SQLite's lock, the request waits for it on the writer thread. On PostgreSQL (a network
    round trip per statement) they run in the threadpool. Never for long work
    (retraining, imports): nothing else runs while it does.
    """
    setattr(endpoint, _QUEUED, True)
    return endpoint


def _queued(endpoint: Callable[..., Any]) -> Callable[..., Any]:
    committing = _committing(endpoint)

    @functools.wraps(endpoint)
    async def run_queued(*args: Any, **kwargs: Any) -> Any:
        session = _request_session(kwargs)
        writer: ThreadPoolExecutor | None = session.info.get(_WRITER) if session else None
        call = functools.partial(committing, *args, **kwargs)
        if writer is None:
            return await run_in_threadpool(call)
        assert session is not None
        while True:
            try:
                with writes_without_waiting():
                    return call()
            except WriterBusy as busy:
                session.rollback()
                if busy.gate is None:
                    break  # another process holds SQLite's lock: wait in the writer thread
                await _until_open(busy.gate)
            except BaseException:
                # Now, not later in the threadpool: the write lock must not be held across
                # an await, where every other write would meet it.
                session.rollback()
                raise
        # Shielded like anyio's threadpool: a client that goes away must not get the
        # session rolled back under the writer thread's feet.
        with anyio.CancelScope(shield=True):
            return await asyncio.wrap_future(writer.submit(call))

    return run_queued


async def run_short_read(engine: Engine, read: Callable[..., T], *args: Any) -> T:
    """A short read (a lookup by key) for an async endpoint: on SQLite right here on the
    event loop (a WAL reader never waits for a writer, and the trip through the threadpool
    cost more than the read), elsewhere in the threadpool (a network round trip)."""
    if is_sqlite(engine):
        return read(*args)
    return await run_in_threadpool(read, *args)


async def _until_open(gate: SqliteWriterGate) -> None:
    loop = asyncio.get_running_loop()
    opened: asyncio.Future[None] = loop.create_future()

    def wake() -> None:
        if not opened.done():
            opened.set_result(None)

    def wake_from_any_thread() -> None:
        with contextlib.suppress(RuntimeError):  # the loop has closed (shutting down)
            loop.call_soon_threadsafe(wake)

    gate.when_open(wake_from_any_thread)
    await opened


def _committing(endpoint: Callable[..., Any]) -> Callable[..., Any]:
    @functools.wraps(endpoint)
    def run_and_commit(*args: Any, **kwargs: Any) -> Any:
        result = endpoint(*args, **kwargs)
        session = _request_session(kwargs)
        if session is not None and session.in_transaction():
            session.commit()
        return result

    return run_and_commit


def _close(session: Session) -> None:
    session.close()


async def get_read_session(request: Request) -> AsyncIterator[Session]:
    """A read-only session (plain BEGIN on SQLite): never queues behind writers."""
    session: Session = request.app.state.runtime.read_sessionmaker()
    try:
        yield session
    finally:
        await asyncio.shield(run_in_threadpool(_close, session))


# scope="function": the commit happens before the response is sent, so a 200 means stored.
SessionDep = Annotated[Session, Depends(get_session, scope="function")]
ReadSessionDep = Annotated[Session, Depends(get_read_session, scope="function")]
