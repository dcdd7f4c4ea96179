"""The activation gate: a candidate must not regress on the held-out teacher dialogs.

Both policies are scored on the same held-out dialogs, each through its own θ (the features
φ(b) depend on the belief, hence on θ). The candidate is activated unless its accuracy falls
more than the tolerance below the active version's.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import asdict, dataclass
from typing import Any


@dataclass(frozen=True)
class GateDecision:
    """Whether a candidate may be activated, and why (stored with the version)."""

    accepted: bool
    reason: str
    candidate_accuracy: float | None
    active_accuracy: float | None
    compared_with: int | None
    tolerance: float
    held_out_dialogs: int
    held_out_turns: int

    def to_dict(self) -> dict[str, Any]:
        return {"decision": "accepted" if self.accepted else "rejected", **asdict(self)}


def held_out_accuracy(policy: Any, model: Any, dialogs: Sequence[Any]) -> float | None:
    """Agreement with the recorded teacher labels; None when nothing is labeled."""
    from ozmimic.belief import BeliefTracker
    from ozmimic.learning.retrain import policy_accuracy

    if policy is None or not dialogs:
        return None
    accuracy = policy_accuracy(policy, BeliefTracker(model), dialogs)
    return None if math.isnan(accuracy) else accuracy


def held_out_calibration(policy: Any, model: Any, dialogs: Sequence[Any]) -> dict[str, Any] | None:
    """Reliability of the policy's confidence on the held-out dialogs (see
    ``learning.evaluation.reliability``); None when nothing is labeled."""
    from ozmimic.belief import BeliefTracker
    from ozmimic.learning.dataset import build_dataset
    from ozmimic.learning.evaluation import reliability

    if policy is None or not dialogs:
        return None
    data = build_dataset(BeliefTracker(model), dialogs)
    return reliability(policy, data.X, data.y)


def decide(
    candidate: Any,
    active_policy: Any | None,
    active_model: Any,
    active_id: int,
    held_out: Sequence[Any],
    held_out_turns: int,
    tolerance: float,
) -> GateDecision:
    """``candidate`` is a RetrainResult; the active version is (policy, θ, id)."""
    candidate_accuracy = held_out_accuracy(candidate.policy, candidate.model, held_out)
    active_accuracy = held_out_accuracy(active_policy, active_model, held_out)

    def verdict(accepted: bool, reason: str) -> GateDecision:
        return GateDecision(
            accepted=accepted,
            reason=reason,
            candidate_accuracy=candidate_accuracy,
            active_accuracy=active_accuracy,
            compared_with=active_id,
            tolerance=tolerance,
            held_out_dialogs=len(held_out),
            held_out_turns=held_out_turns,
        )

    if candidate_accuracy is None:
        return verdict(True, "no held-out teacher data yet: nothing to compare on")
    if active_accuracy is None:
        return verdict(True, f"version {active_id} has no policy to compare with")
    if candidate_accuracy < active_accuracy - tolerance:
        return verdict(
            False,
            f"regression on held-out teacher data: accuracy {candidate_accuracy:.3f} < "
            f"{active_accuracy:.3f} (version {active_id}) - tolerance {tolerance:.3f}",
        )
    return verdict(
        True,
        f"held-out accuracy {candidate_accuracy:.3f} vs {active_accuracy:.3f} "
        f"(version {active_id}), within tolerance {tolerance:.3f}",
    )


@dataclass(frozen=True)
class ThetaChoice:
    """Which θ a new policy acts under: the one its wizards saw, or EM's new estimate.

    The policy is trained on the φ the wizards saw, so the θ they saw is the safe choice;
    EM's θ is adopted only if, on the evaluation dialogs, the policy agrees with the
    wizards at least as often when it sees beliefs built with it.
    """

    chosen: str  # "em" or "kept"
    reason: str
    kept_accuracy: float | None
    em_accuracy: float | None

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


def choose_theta(
    policy: Any, kept: Any, learned: Any | None, dialogs: Sequence[Any]
) -> ThetaChoice:
    """``kept`` is the θ the wizards saw (the active one), ``learned`` EM's (or None)."""
    if learned is None:
        return ThetaChoice("kept", "θ not re-estimated (static retrain)", None, None)
    kept_accuracy = held_out_accuracy(policy, kept, dialogs)
    em_accuracy = held_out_accuracy(policy, learned, dialogs)
    if kept_accuracy is None or em_accuracy is None:
        return ThetaChoice(
            "kept", "no evaluation dialog to compare the θs on", kept_accuracy, em_accuracy
        )
    if em_accuracy >= kept_accuracy:
        return ThetaChoice(
            "em",
            f"EM's θ: agreement {em_accuracy:.3f} ≥ {kept_accuracy:.3f} under the θ shown",
            kept_accuracy,
            em_accuracy,
        )
    return ThetaChoice(
        "kept",
        f"the θ shown: EM's θ would lower agreement to {em_accuracy:.3f} from {kept_accuracy:.3f}",
        kept_accuracy,
        em_accuracy,
    )
