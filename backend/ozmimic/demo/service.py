"""Demo robots: background threads that play robot + visitor through the real REST API."""

from __future__ import annotations

import secrets
import threading
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any

import httpx
import numpy as np
from sqlalchemy.orm import Session, sessionmaker

from ozmimic.auth import service as auth_service
from ozmimic.belief import DialogModel, Evidence
from ozmimic.belief.sampling import ModelVisitor
from ozmimic.demo.schemas import DemoVisitorCreate, DemoVisitorOut
from ozmimic.dialogs.codec import stored_of_evidence, wire_observation
from ozmimic.domain import Domain
from ozmimic.errors import Conflict
from ozmimic.registry.repository import ModelVersionRepository
from ozmimic.sim.recognizer import Recognizer
from ozmimic.sim.users import make_user

# Long-poll window of one next-action request; the thread re-polls until it is told to stop.
POLL_SECONDS = 20
# A demo nobody attends to must not live for ever (and keep its robot token valid).
MAX_IDLE_SECONDS = 15 * 60
MAX_TURNS = 100
# Each demo robot is a thread polling this server: bound them so nobody can flood it.
MAX_RUNNING_VISITORS = 8
# The token is committed with the request that started the demo; until then it is unknown.
UNAUTHORISED_RETRY_SECONDS = 10.0


# What a demo visitor "says" for each user act (the transcript the console shows).
SENTENCES = {
    "affirm": "Yes, please.",
    "negate": "No, thanks.",
    "request_more": "Tell me more about it!",
    "request_stop": "I think I have seen enough.",
    "ask_on-topic": "How old is it?",
    "ask_off-topic": "Where is the cafeteria?",
    "silence": "",
}
# The exhibits a demo robot stands beside (the dialog's `exhibit`).
EXHIBITS = ("the blue whale skeleton", "the Egyptian mummy", "the moon rock", "the T. rex skull")


def transcript_of(evidence: Evidence) -> str | None:
    """What the recogniser heard: the sentence of its best user act hypothesis."""
    hypotheses = evidence.user_act
    heard: str | None
    if isinstance(hypotheses, Mapping):
        heard = max(hypotheses, key=hypotheses.__getitem__) if hypotheses else None
    else:
        heard = hypotheses
    if heard is None:
        return None
    return SENTENCES.get(str(heard), f"({heard})") or None  # silence: nothing heard


def observation_body(turn: int, evidence: Evidence) -> dict[str, Any]:
    """An `Evidence` as the robot contract's observation JSON, with its transcript."""
    body = wire_observation(turn, stored_of_evidence(evidence))
    transcript = transcript_of(evidence)
    if transcript is not None:
        body["transcript"] = transcript
    return body


@dataclass
class DemoRobot:
    """One simulated robot with one simulated visitor, driving one dialog to its end."""

    id: str
    base_url: str
    token: str
    robot: str
    request: DemoVisitorCreate
    http_timeout: float = POLL_SECONDS + 30
    # Teaching mode: the visitor is sampled from this θ instead of the rule-based simulator.
    model: DialogModel | None = None
    dialog_id: int | None = None
    status: str = "starting"
    turns: int = 0
    error: str | None = None
    stop_event: threading.Event = field(default_factory=threading.Event)
    on_exit: list[Callable[[DemoRobot], None]] = field(default_factory=list)

    def out(self) -> DemoVisitorOut:
        return DemoVisitorOut(
            id=self.id,
            dialog_id=self.dialog_id,
            robot=self.robot,
            user_type=self.request.user_type,
            mode=self.request.mode,
            status=self.status,
            turns=self.turns,
            error=self.error,
        )

    def start(self) -> threading.Thread:
        thread = threading.Thread(target=self.run, name=f"demo-{self.robot}", daemon=True)
        thread.start()
        return thread

    def run(self) -> None:
        try:
            with httpx.Client(
                base_url=self.base_url,
                headers={"Authorization": f"Bearer {self.token}"},
                timeout=self.http_timeout,
            ) as http:
                self._open(http)
                self._drive(http)
        except Exception as error:  # the thread's last word must reach the console
            self.status, self.error = "failed", f"{type(error).__name__}: {error}"
        finally:
            for callback in self.on_exit:
                callback(self)

    def _open(self, http: httpx.Client) -> None:
        body: dict[str, Any] = {
            "robot": self.robot,
            "mode": self.request.mode,
            "exhibit": EXHIBITS[sum(map(ord, self.id)) % len(EXHIBITS)],
            "metadata": {
                "demo": True,
                "user_type": self.request.user_type,
                **({"teaching": True} if self.model is not None else {}),
            },
        }
        if self.request.beta is not None:
            body["beta"] = self.request.beta
        deadline = time.monotonic() + UNAUTHORISED_RETRY_SECONDS
        while True:
            response = http.post(
                "/api/v1/dialogs", json=body, headers={"Idempotency-Key": f"{self.robot}-open"}
            )
            if response.status_code != 401 or time.monotonic() > deadline:
                break
            if self.stop_event.wait(0.05):
                return
        response.raise_for_status()
        self.dialog_id = int(response.json()["id"])
        self.status = "running"

    def _drive(self, http: httpx.Client) -> None:
        if self.dialog_id is None:
            return
        seed = self.request.seed if self.request.seed is not None else secrets.randbits(31)
        rng = np.random.default_rng(seed)
        respond = self._visitor(rng)
        path = f"/api/v1/dialogs/{self.dialog_id}"
        idle_since = time.monotonic()
        while not self.stop_event.is_set():
            response = http.get(f"{path}/next-action", params={"wait": POLL_SECONDS})
            if response.status_code == 204:
                if time.monotonic() - idle_since > MAX_IDLE_SECONDS or self.turns >= MAX_TURNS:
                    http.post(f"{path}/end", json={"reason": "demo_idle"})
                    break
                continue
            if response.status_code in (404, 409, 410):
                break  # ended elsewhere (the wizard, an admin)
            if response.status_code == 503:  # overloaded or restarting: as asked, poll again
                if self.stop_event.wait(float(response.headers.get("retry-after", 1))):
                    break
                continue
            response.raise_for_status()
            action = response.json()
            turn, act = int(action["turn"]), str(action["action"])
            # The robot speaks; a stop request cuts the wait short.
            if self.stop_event.wait(self.request.pace_seconds):
                break
            evidence = respond(act)
            posted = http.post(
                f"{path}/observations",
                json=observation_body(turn, evidence),
                headers={"Idempotency-Key": f"{self.robot}-turn-{turn}"},
            )
            posted.raise_for_status()
            self.turns += 1
            idle_since = time.monotonic()
            if posted.json().get("done"):
                break
        self.status = "stopped" if self.stop_event.is_set() else "finished"

    def _visitor(self, rng: np.random.Generator) -> Callable[[str], Evidence]:
        """What the robot perceives after each act: θ's own visitor, or a simulated person
        heard through the simulated recogniser."""
        if self.model is not None:
            return ModelVisitor(self.model, rng).respond
        visitor = make_user(self.request.user_type, rng)
        recognizer = Recognizer(rng)
        return lambda act: recognizer.observe(visitor.respond(act), act)


class DemoVisitors:
    """The demo robots of this process; each gets its own robot token, revoked at its end."""

    def __init__(self, sessions: sessionmaker[Session]) -> None:
        self._sessions = sessions
        self._robots: dict[str, DemoRobot] = {}
        self._lock = threading.Lock()

    def start(
        self,
        session: Session,
        base_url: str,
        request: DemoVisitorCreate,
        actor: str,
        domain: Domain | None = None,
    ) -> DemoRobot:
        """Make the robot's token in the caller's transaction and start the robot's thread.

        The thread's first request waits for that transaction to commit (on SQLite the
        request holds the write lock), so nothing here may wait for the thread.
        """
        with self._lock:
            running = sum(d.status in ("starting", "running") for d in self._robots.values())
        if running >= MAX_RUNNING_VISITORS:
            raise Conflict(
                f"{running} demo visitors are already running (at most "
                f"{MAX_RUNNING_VISITORS}); stop one with DELETE /api/v1/demo/visitors/{{id}}"
            )
        demo_id = secrets.token_hex(4)
        robot = f"demo-{request.user_type}-{demo_id}"
        record, token = auth_service.create_token(
            session, f"demo visitor {robot}", "robot", robot, actor=actor
        )
        session.flush()
        token_id = record.id
        demo = DemoRobot(
            id=demo_id,
            base_url=base_url,
            token=token,
            robot=robot,
            request=request,
            model=_active_model(session, domain) if request.user_type == "model" else None,
        )
        demo.on_exit.append(lambda d: self._revoke(d, token_id, actor))
        with self._lock:
            self._robots[demo_id] = demo
        demo.start()
        return demo

    def list(self) -> list[DemoRobot]:
        with self._lock:
            return list(self._robots.values())

    def get(self, demo_id: str) -> DemoRobot | None:
        with self._lock:
            return self._robots.get(demo_id)

    def stop(self, demo_id: str) -> DemoRobot | None:
        demo = self.get(demo_id)
        if demo is not None:
            demo.stop_event.set()
        return demo

    def _revoke(self, demo: DemoRobot, token_id: int, actor: str) -> None:
        # The token dies with its robot: a demo leaves no valid credentials behind. This
        # thread is outside any request, so it is its own unit of work.
        try:
            with self._sessions.begin() as session:
                auth_service.revoke_token(session, token_id, actor)
        except Exception as error:
            demo.error = demo.error or f"token not revoked: {error}"


def _active_model(session: Session, domain: Domain | None) -> DialogModel:
    if domain is None:
        raise Conflict("teaching mode needs the server's domain", field="user_type")
    versions = ModelVersionRepository(session)
    active_id = versions.active_id()
    active = versions.get(active_id) if active_id is not None else None
    if active is None:
        raise Conflict("no active model version to sample a visitor from", field="user_type")
    return DialogModel.from_dict(active.theta, domain)
