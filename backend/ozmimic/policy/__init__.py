"""Policies over beliefs: the learned imitation policy and the scripted teachers.

>>> import numpy as np
>>> from ozmimic.policy import ImitationPolicy
>>> X = np.array([[0.1], [0.2], [0.8], [0.9]] * 5)
>>> y = ["end", "end", "present", "present"] * 5
>>> policy = ImitationPolicy(estimator="decision_tree").fit(X, y)
>>> policy.rank([0.95], k=1)
[('present', 0.9...)]
"""

from ozmimic.policy.imitation import ImitationPolicy
from ozmimic.policy.teachers import (
    TEACHERS,
    BeliefView,
    GuessingTeacher,
    PoliteTeacher,
    StrictTeacher,
    Teacher,
    get_teacher,
)

__all__ = [
    "TEACHERS",
    "BeliefView",
    "GuessingTeacher",
    "ImitationPolicy",
    "PoliteTeacher",
    "StrictTeacher",
    "Teacher",
    "get_teacher",
]
