"""`ozmimic robot-sim`: N simulated robots, each with simulated visitors and a scripted wizard.

Every robot is a thread speaking only the public HTTP API (``ozmimic.client``): it opens a
dialog, the scripted teacher decides (or labels) each turn from the belief the server
returned, the robot long-polls for the act, lets its visitor react, and reports the
observation. The whole loop runs without hardware.

In supervised mode the scripted wizard stays silent on a share of the turns (``silence``):
the server's proposal then runs out its countdown and the robot gets it at the deadline,
unlabelled, as with a supervisor who agrees by saying nothing; on the other turns the
wizard decides (an override, or an accept of the proposal) before the deadline.
"""

from __future__ import annotations

import random
import statistics
import threading
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from datetime import datetime
from typing import Any

from ozmimic.client import RobotClient, WizardClient
from ozmimic.dialogs.schemas import NextAction

MAX_TURNS = 40
# How long past a proposal's deadline (or a decision) the robot waits for its act.
ACT_TIMEOUT_SECONDS = 10.0


@dataclass(frozen=True)
class SimulationConfig:
    url: str
    admin_token: str
    robots: int = 4
    dialogs_per_robot: int = 5
    mode: str = "wizard"
    beta: float | None = None
    teacher: str = "polite"
    user_kind: str = "mixture"
    seed: int = 0
    silence: float = 0.5  # supervised: share of proposals the wizard lets run out
    robot_prefix: str = "sim-robot"


@dataclass
class SimulationReport:
    dialogs: int = 0
    turns: int = 0
    seconds: float = 0.0
    observation_ms: list[float] = field(default_factory=list)
    errors: list[str] = field(default_factory=list)
    dialog_ids: list[int] = field(default_factory=list)
    # Acts the policy decided (source "policy"), and how many of them the scripted wizard,
    # deciding from the same belief, wanted too.
    policy_turns: int = 0
    policy_agreed: int = 0
    # supervised: proposals the wizard let run out (committed at their deadline).
    deadline_turns: int = 0

    @property
    def agreement(self) -> float | None:
        """Share of the policy's acts equal to the scripted wizard's; None without any."""
        return self.policy_agreed / self.policy_turns if self.policy_turns else None

    def agreement_line(self, teacher: str) -> str:
        """What `ozmimic robot-sim` prints in autonomous, dagger and supervised mode."""
        if self.agreement is None:
            return f"agreement with the scripted {teacher} wizard: no act was the policy's"
        line = (
            f"agreement of the policy's acts with the scripted {teacher} wizard: "
            f"{self.agreement:.3f} ({self.policy_agreed} of {self.policy_turns} policy turns)"
        )
        if self.deadline_turns:
            line += f"; {self.deadline_turns} committed at their deadline, unlabelled"
        return line

    @property
    def p50_ms(self) -> float:
        return statistics.median(self.observation_ms) if self.observation_ms else 0.0

    @property
    def p99_ms(self) -> float:
        if not self.observation_ms:
            return 0.0
        ordered = sorted(self.observation_ms)
        return ordered[min(len(ordered) - 1, int(0.99 * len(ordered)))]


class _Marginals:
    """Adapter: the teachers read `.marginals`, which is what the server returns."""

    def __init__(self, marginals: Mapping[str, Mapping[str, float]]) -> None:
        self.marginals = marginals


Visitor = Callable[[str], dict[str, Any]]


def make_visitor_factory(user_kind: str, seed: int) -> Callable[[int], Visitor]:
    """Visitors from ``ozmimic.sim`` (the paper's user simulator behind a noisy recogniser)."""
    import numpy as np

    from ozmimic.sim.environment import SimulatedEnvironment
    from ozmimic.sim.recognizer import Recognizer
    from ozmimic.sim.users import make_user

    def factory(index: int) -> Visitor:
        rng = np.random.default_rng(seed * 100_003 + index)
        environment = SimulatedEnvironment(lambda _: make_user(user_kind, rng), Recognizer(rng))
        environment.reset(index)

        def react(act: str) -> dict[str, Any]:
            evidence = environment.observe(act)
            observed: dict[str, Any] = {}
            for name in ("user_act", "attention", "o_more", "o_quest"):
                value = getattr(evidence, name)
                if value is not None:
                    observed[name] = dict(value) if isinstance(value, Mapping) else value
            return observed

        return react

    return factory


def _run_robot(
    index: int,
    config: SimulationConfig,
    robot_token: str,
    wizard_token: str,
    report: SimulationReport,
    lock: threading.Lock,
) -> None:
    from ozmimic.policy import get_teacher

    name = f"{config.robot_prefix}-{index}"
    teacher = get_teacher(config.teacher)
    visitors = make_visitor_factory(config.user_kind, config.seed)
    rng = random.Random(config.seed * 7919 + index)
    with (
        RobotClient(config.url, robot_token) as robot,
        WizardClient(config.url, wizard_token) as wizard,
    ):
        for number in range(config.dialogs_per_robot):
            visitor = visitors(index * 10_000 + number + rng.randrange(1000))
            dialog = robot.open_dialog(name, config.mode, beta=config.beta)
            belief: Mapping[str, Mapping[str, float]] = dialog.belief
            pending = dialog.pending
            previous: str | None = None
            turns = policy_turns = policy_agreed = deadline_turns = 0
            for turn in range(1, MAX_TURNS + 1):
                wanted = teacher.decide(_Marginals(belief), previous)
                counting_down = pending is not None and pending.deadline is not None
                silent = counting_down and rng.random() < config.silence
                if not silent:
                    wizard.decide(dialog.id, turn, wanted)
                action = _await_act(robot, dialog.id, pending.deadline if silent else None)
                if action is None:
                    raise RuntimeError(f"dialog {dialog.id} turn {turn}: no act in time")
                if action.source == "policy":
                    policy_turns += 1
                    policy_agreed += action.action == wanted
                    deadline_turns += silent
                observed = visitor(action.action)
                started = time.perf_counter()
                result = robot.observe(dialog.id, turn, **observed)
                elapsed = (time.perf_counter() - started) * 1000.0
                turns += 1
                with lock:
                    report.observation_ms.append(elapsed)
                belief, previous, pending = result.belief, action.action, result.pending
                if result.done:
                    break
            else:
                robot.end(dialog.id, "max_turns")
            with lock:
                report.dialogs += 1
                report.turns += turns
                report.policy_turns += policy_turns
                report.policy_agreed += policy_agreed
                report.deadline_turns += deadline_turns
                report.dialog_ids.append(dialog.id)


def _await_act(robot: RobotClient, dialog_id: int, deadline: datetime | None) -> NextAction | None:
    """The turn's act: decided now, or (``deadline``) when the proposal runs out."""
    give_up = time.time() + ACT_TIMEOUT_SECONDS
    if deadline is not None:
        give_up += max(0.0, deadline.timestamp() - time.time())
    while (remaining := give_up - time.time()) > 0:
        action = robot.next_action(dialog_id, wait=min(remaining, 30.0))
        if action is not None:
            return action
    return None


def run_simulation(config: SimulationConfig) -> SimulationReport:
    """Run every robot to completion; errors are collected, not raised."""
    report = SimulationReport()
    lock = threading.Lock()
    with WizardClient(config.url, config.admin_token) as admin:
        wizard_token = admin.create_token("robot-sim wizard", "wizard")
        robot_tokens = [
            admin.create_token(f"robot-sim {i}", "robot", f"{config.robot_prefix}-{i}")
            for i in range(config.robots)
        ]

    def guarded(index: int) -> None:
        try:
            _run_robot(index, config, robot_tokens[index], wizard_token, report, lock)
        except Exception as error:  # a failing robot must not hide the others' results
            with lock:
                report.errors.append(f"robot {index}: {error!r}")

    started = time.perf_counter()
    threads = [threading.Thread(target=guarded, args=(i,)) for i in range(config.robots)]
    for thread in threads:
        thread.start()
    for thread in threads:
        thread.join()
    report.seconds = time.perf_counter() - started
    return report
