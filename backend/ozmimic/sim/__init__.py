"""Simulation: the paper's user simulator, a noisy recogniser, and the experiment.

    >>> import numpy as np
    >>> from ozmimic.sim import Recognizer, make_user
    >>> rng = np.random.default_rng(0)
    >>> user = make_user("passive", rng)
    >>> user.reset()
    >>> reaction = user.respond("offer_questions")
    >>> evidence = Recognizer(rng).observe(reaction, "offer_questions")

The experiment (`ozmimic.sim.experiment`, `ozmimic.sim.report`) is imported on demand:
it pulls in joblib and matplotlib.
"""

from ozmimic.sim.environment import SimulatedEnvironment
from ozmimic.sim.recognizer import Recognizer
from ozmimic.sim.users import (
    PROFILES,
    USER_TYPES,
    MixtureUser,
    SimulatedUser,
    UserProfile,
    UserReaction,
    UserSchedule,
    make_user,
)

__all__ = [
    "PROFILES",
    "USER_TYPES",
    "MixtureUser",
    "Recognizer",
    "SimulatedEnvironment",
    "SimulatedUser",
    "UserProfile",
    "UserReaction",
    "UserSchedule",
    "make_user",
]
