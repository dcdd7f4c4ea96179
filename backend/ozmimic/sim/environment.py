"""A simulated world for the dialog loop: users behind a noisy recogniser."""

from __future__ import annotations

from collections.abc import Callable

from ozmimic.belief import Evidence
from ozmimic.sim.recognizer import Recognizer
from ozmimic.sim.users import User


class SimulatedEnvironment:
    """An `Environment` (learning/lifelong.py): dialog number → user, act → evidence."""

    def __init__(self, user_for: Callable[[int], User], recognizer: Recognizer) -> None:
        self.user_for = user_for
        self.recognizer = recognizer
        self.user: User | None = None

    def reset(self, dialog: int) -> str | None:
        self.user = self.user_for(dialog)
        self.user.reset()
        return self.user.name

    def observe(self, act: str) -> Evidence:
        if self.user is None:
            raise RuntimeError("reset() starts a dialog before observe()")
        return self.recognizer.observe(self.user.respond(act), act)
