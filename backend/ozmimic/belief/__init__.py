"""Belief tracking in the dialog DBN: the model θ, the exact filter, EM.

>>> from ozmimic.domain import load_domain
>>> from ozmimic.belief import BeliefTracker, DialogModel, Evidence
>>> tracker = BeliefTracker(DialogModel.from_domain(load_domain("museum")))
>>> state, post = tracker.update(tracker.initial_state(), "offer_more",
...                              Evidence(user_act="affirm", attention=0.9))
>>> round(post.marginals["g_more"]["true"], 3) > 0.9
True
"""

from ozmimic.belief.evidence import Evidence
from ozmimic.belief.learning import DialogRecord, ParameterLearner, log_likelihood
from ozmimic.belief.model import DialogModel
from ozmimic.belief.tracker import BeliefState, BeliefTracker, ImpossibleEvidenceError, Posterior

__all__ = [
    "BeliefState",
    "BeliefTracker",
    "DialogModel",
    "DialogRecord",
    "Evidence",
    "ImpossibleEvidenceError",
    "ParameterLearner",
    "Posterior",
    "log_likelihood",
]
