"""The SQLite writer gate serves waiting threads in order, before writers that may not wait.

The event loop's writers never wait (they are told `WriterBusy` and retry when the gate
opens). With a plain lock the loop took the gate again the moment a holder committed,
ahead of the thread that had been waiting (the deadline worker), for a whole burst of
observations. These tests hold the gate with stand-in connections: the gate only compares
them by identity.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable

import pytest
from sqlalchemy.exc import OperationalError

from ozmimic.db.engine import SqliteWriterGate, WriterBusy


class Waiter:
    """A thread that takes the gate (waiting for it), notes it, and gives it back on cue."""

    def __init__(self, gate: SqliteWriterGate, name: str, served: list[str]) -> None:
        self.gate, self.name, self.served = gate, name, served
        self.give_back = threading.Event()
        self.error: BaseException | None = None
        self.thread = threading.Thread(target=self._run, daemon=True)

    def _run(self) -> None:
        try:
            self.gate.acquire(self, wait=True)
        except BaseException as error:
            self.error = error
            return
        self.served.append(self.name)
        self.give_back.wait(10)
        self.gate.release(self)

    def start_and_queue(self, queued: int) -> Waiter:
        self.thread.start()
        _until(lambda: self.gate.waiting == queued)
        return self


def _until(condition: Callable[[], bool], seconds: float = 10.0) -> None:
    deadline = time.monotonic() + seconds
    while not condition():
        assert time.monotonic() < deadline, "the condition never held"
        time.sleep(0.001)


def test_a_waiting_thread_is_served_before_a_writer_that_may_not_wait() -> None:
    gate, served = SqliteWriterGate(timeout_seconds=10), list[str]()
    holder, loop = object(), object()
    gate.acquire(holder)
    worker = Waiter(gate, "worker", served).start_and_queue(1)
    gate.release(holder)
    # Right after the commit, before the woken thread has run: the loop must not barge in.
    with pytest.raises(WriterBusy) as busy:
        gate.acquire(loop, wait=False)
    assert busy.value.gate is gate
    _until(lambda: served == ["worker"])
    opened: list[str] = []
    gate.when_open(lambda: opened.append("loop may retry"))
    assert opened == []  # the worker still holds it
    worker.give_back.set()
    worker.thread.join(10)
    assert opened == ["loop may retry"]
    gate.acquire(loop, wait=False)  # free and nobody queued: taken at once
    gate.release(loop)


def test_waiting_threads_are_served_first_come_first_served() -> None:
    gate, served = SqliteWriterGate(timeout_seconds=10), list[str]()
    holder = object()
    gate.acquire(holder)
    waiters = [Waiter(gate, f"w{n}", served).start_and_queue(n + 1) for n in range(4)]
    gate.release(holder)
    for n, waiter in enumerate(waiters):
        _until(lambda n=n: len(served) == n + 1)  # type: ignore[misc]
        waiter.give_back.set()
        waiter.thread.join(10)
    assert served == ["w0", "w1", "w2", "w3"]
    assert gate.waiting == 0


def test_a_thread_that_times_out_leaves_the_queue_and_opens_the_gate_to_others() -> None:
    gate, served = SqliteWriterGate(timeout_seconds=0.2), list[str]()
    holder = object()
    gate.acquire(holder)
    late = Waiter(gate, "late", served).start_and_queue(1)
    late.thread.join(10)
    assert isinstance(late.error, OperationalError) and "writer gate timeout" in str(late.error)
    assert served == [] and gate.waiting == 0
    opened: list[str] = []
    gate.when_open(lambda: opened.append("open"))
    gate.release(holder)
    assert opened == ["open"]
