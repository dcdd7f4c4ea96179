"""The one learning configuration: what every retrain of the service runs.

`SERVICE_LEARNING` is read by the service's retrain job and by the experiment's
``service`` protocol, so a figure reported for "the service's configuration" is measured
on exactly these settings. What only a scripted teacher can give (relabelling rebuilt
beliefs, dialogs sampled from θ and labelled by it, boundary queries) is not here: it is a
`SimulationOptions`, which the service never builds.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Literal

if TYPE_CHECKING:
    from ozmimic.belief import DialogModel
    from ozmimic.learning.dataset import LabeledDialog, Labeler

Pairing = Literal["shown", "rebuilt"]


@dataclass(frozen=True)
class LearningConfig:
    """How a retrain learns π̂ from wizard-labelled dialogs.

    - `candidates`: estimators compared by cross-validation; `cv` folds, grouped by dialog
      when `group_folds` (a dialog's turns share a visitor and a belief trajectory, so
      scoring a turn with a model that saw its neighbours flatters the policy).
    - `pairing`: which φ a stored label is paired with. ``"shown"``: the φ the wizard saw
      when deciding (stored with the turn), so a re-estimated θ never moves a label onto
      a belief its wizard never looked at; ``"rebuilt"``: φ recomputed under the new θ
      (only right when a scripted teacher relabels the rebuilt beliefs).
    - `calibrate`: temperature-scale every estimator's probabilities on its out-of-fold
      predictions, so the confidence shown with a suggestion means what it says.
    - `learn_model`: re-estimate θ by EM; the new θ is used for acting only if the
      policy agrees with the wizards no worse under it (`retraining.gate.choose_theta`).
    """

    candidates: tuple[str, ...] = ("linear_svm", "random_forest")
    cv: int = 3
    group_folds: bool = True
    derived_features: bool = True
    calibrate: bool = True
    pairing: Pairing = "shown"
    learn_model: bool = True
    em_max_iter: int = 30
    em_prior: str = "anchored"
    em_prior_strength: float = 10.0


SERVICE_LEARNING = LearningConfig()


@dataclass(frozen=True)
class SimulationOptions:
    """Additions that need a scripted teacher; never available to the service.

    - `relabel`: the teacher labels every rebuilt belief (pairs (b, π*(b)) under new θ).
    - `augment`: given θ, extra dialogs (e.g. sampled from θ and labelled by the teacher).
    - `teacher_queries`: ask the teacher about beliefs next to its decision boundaries.
    """

    relabel: Labeler | None = field(default=None, repr=False)
    augment: Callable[[DialogModel], Sequence[LabeledDialog]] | None = field(
        default=None, repr=False
    )
    teacher_queries: bool = False
