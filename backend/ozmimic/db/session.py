"""The request's unit of work: commit on success, roll back on error, nothing else commits."""

from __future__ import annotations

import asyncio
import contextlib
from collections.abc import AsyncIterator, Callable
from typing import Annotated

from fastapi import Depends, Request
from sqlalchemy import event
from sqlalchemy.orm import Session
from starlette.concurrency import run_in_threadpool

_ON_COMMIT = "ozmimic_on_commit"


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

    On SQLite, requests with a session take turns on an asyncio lock first: SQLite has one
    writer at a time, and queuing on the event loop wakes the next request at once, where
    SQLite's busy handler sleep-polls and threads parked on a lock can starve the threadpool.
    """
    session: Session = request.app.state.sessionmaker()
    writer_lock: asyncio.Lock | None = getattr(request.app.state, "sqlite_writer_lock", None)
    async with writer_lock if writer_lock is not None else contextlib.nullcontext():
        try:
            yield session
        except BaseException:
            # Shielded: a client that disconnects must not leave a transaction open.
            await asyncio.shield(run_in_threadpool(_rollback, session))
            raise
        await asyncio.shield(run_in_threadpool(_commit, session))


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
