"""Simulated robots (threads speaking ozmimic.client) that survive server and database faults.

`RetryingTransport` resends a request unchanged — same body, same Idempotency-Key — while
the server is unreachable or answers 503, so a robot rides through a restart the way a real
one with a patient retry policy would, and the test can count what it rode through.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import httpx

from ozmimic.client import RobotClient, WizardClient

ACTS = ("present", "offer_more", "present", "offer_questions", "present")
REPLIES = {"present": "silence", "offer_more": "affirm", "offer_questions": "negate"}


class RetryingTransport(httpx.HTTPTransport):
    """Retries connection failures and 503s for up to ``patience`` seconds."""

    def __init__(self, patience: float = 120.0, pause: float = 0.2) -> None:
        super().__init__()
        self.patience = patience
        self.pause = pause
        self.lock = threading.Lock()
        self.transport_errors = 0
        self.unavailable = 0

    def handle_request(self, request: httpx.Request) -> httpx.Response:
        deadline = time.monotonic() + self.patience
        while True:
            try:
                response = super().handle_request(request)
                # Read the body here: a server killed mid-answer fails the read, which
                # must be retried like a failed connect (the client reads it later).
                if response.status_code != 503:
                    response.read()
            except httpx.TransportError:
                with self.lock:
                    self.transport_errors += 1
                if time.monotonic() > deadline:
                    raise
            else:
                if response.status_code != 503 or time.monotonic() > deadline:
                    return response
                response.read()
                response.close()
                with self.lock:
                    self.unavailable += 1
            time.sleep(self.pause)


@dataclass
class Ack:
    """An observation the server acknowledged (200) and what it answered."""

    dialog_id: int
    turn: int
    belief: dict[str, dict[str, float]]
    done: bool
    at: float


@dataclass
class Fleet:
    """N robots, each with its own token and robot name, and one scripted wizard."""

    url: str
    admin_token: str
    robots: int = 16
    turns_per_dialog: int = len(ACTS) + 1
    prefix: str = "fleet"
    transport: RetryingTransport = field(default_factory=RetryingTransport)
    acks: list[Ack] = field(default_factory=list)
    errors: list[str] = field(default_factory=list)
    finished: list[int] = field(default_factory=list)
    stop: threading.Event = field(default_factory=threading.Event)
    _lock: threading.Lock = field(default_factory=threading.Lock)
    _threads: list[threading.Thread] = field(default_factory=list)

    def _client(self, cls: Callable[..., Any], token: str) -> Any:
        # Retries live in the transport (same key every time), not in the client.
        return cls(self.url, token, retries=0, timeout=30.0, transport=self.transport)

    def start(self, dialogs_per_robot: int | list[int] | None = None) -> None:
        """Start every robot; each runs its budget of dialogs (or until ``stop``)."""
        budgets = (
            dialogs_per_robot
            if isinstance(dialogs_per_robot, list)
            else [dialogs_per_robot] * self.robots  # type: ignore[list-item]
        )
        with WizardClient(self.url, self.admin_token) as admin:
            wizard_token = admin.create_token(f"{self.prefix} wizard", "wizard")
            tokens = [
                admin.create_token(f"{self.prefix} {i}", "robot", f"{self.prefix}-{i}")
                for i in range(self.robots)
            ]
        for index, token in enumerate(tokens):
            thread = threading.Thread(
                target=self._guarded, args=(index, token, wizard_token, budgets[index])
            )
            thread.start()
            self._threads.append(thread)

    def _guarded(self, index: int, token: str, wizard_token: str, budget: int | None) -> None:
        try:
            self._run(index, token, wizard_token, budget)
        except Exception as error:  # reported by the test, never swallowed
            with self._lock:
                self.errors.append(f"robot {index}: {type(error).__name__}: {error}")

    def _run(self, index: int, token: str, wizard_token: str, budget: int | None) -> None:
        name = f"{self.prefix}-{index}"
        robot = self._client(RobotClient, token)
        wizard = self._client(WizardClient, wizard_token)
        done = 0
        with robot, wizard:
            while not self.stop.is_set() and (budget is None or done < budget):
                dialog = robot.open_dialog(name)
                for turn in range(1, self.turns_per_dialog + 1):
                    last = turn == self.turns_per_dialog
                    act = "end" if last else ACTS[(turn - 1) % len(ACTS)]
                    wizard.decide(dialog.id, turn, act)
                    action = robot.next_action(dialog.id, wait=10.0)
                    if action is None or action.turn != turn:
                        raise RuntimeError(f"dialog {dialog.id} turn {turn}: got {action}")
                    result = robot.observe(
                        dialog.id, turn, user_act=REPLIES.get(action.action, "silence")
                    )
                    with self._lock:
                        self.acks.append(
                            Ack(dialog.id, turn, result.belief, result.done, time.monotonic())
                        )
                    if result.done:
                        break
                with self._lock:
                    self.finished.append(dialog.id)
                done += 1

    def wait_for_acks(self, count: int, timeout: float = 120.0) -> None:
        deadline = time.monotonic() + timeout
        while len(self.acks) < count:
            assert not self.errors, self.errors
            assert time.monotonic() < deadline, f"only {len(self.acks)} acks after {timeout} s"
            time.sleep(0.05)

    def join(self, timeout: float = 180.0) -> None:
        deadline = time.monotonic() + timeout
        for thread in self._threads:
            thread.join(max(0.1, deadline - time.monotonic()))
        alive = [t for t in self._threads if t.is_alive()]
        assert not alive, f"{len(alive)} robots still running after {timeout} s"
