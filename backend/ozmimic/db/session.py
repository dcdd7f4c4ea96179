"""The request's unit of work: commit on success, roll back on error, nothing else commits."""

from __future__ import annotations

import asyncio
import functools
from collections.abc import AsyncIterator, Callable
from concurrent.futures import ThreadPoolExecutor
from typing import Annotated, Any

import anyio
from fastapi import Depends, Request
from fastapi.routing import APIRoute
from sqlalchemy import event
from sqlalchemy.orm import Session
from starlette.concurrency import run_in_threadpool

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
    """Mark a short, hot write endpoint (the turn loop) for the SQLite writer queue.

    On SQLite such requests run one after another on a single writer thread: the next one
    starts the moment the last one committed, with no trip through the event loop in
    between and no crowd of threads parked on the write lock, all contending for the GIL
    and each stretching the holder's turn. On PostgreSQL they run in the threadpool.
    Never for long work (retraining, imports): everything behind it would wait.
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
        # Shielded like anyio's threadpool: a client that goes away must not get the
        # session rolled back under the writer thread's feet.
        with anyio.CancelScope(shield=True):
            return await asyncio.wrap_future(writer.submit(call))

    return run_queued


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
