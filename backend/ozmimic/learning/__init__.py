"""Learning the wizard's policy: the teacher dataset, retraining, Algorithm 1.

`retrain(dialogs, base_model, config)` is the step the service runs on recorded dialogs;
`run_lifelong` is Algorithm 1 (lifelong imitation learning) over an `Environment`.
"""

from ozmimic.learning.config import SERVICE_LEARNING, LearningConfig, SimulationOptions
from ozmimic.learning.dataset import LabeledDialog, TeacherDataset, build_dataset
from ozmimic.learning.lifelong import BetaSchedule, LifelongConfig, run_dialog, run_lifelong
from ozmimic.learning.retrain import (
    NotEnoughDataError,
    RetrainConfig,
    RetrainResult,
    classification_metrics,
    retrain,
)

__all__ = [
    "SERVICE_LEARNING",
    "BetaSchedule",
    "LabeledDialog",
    "LearningConfig",
    "LifelongConfig",
    "NotEnoughDataError",
    "RetrainConfig",
    "RetrainResult",
    "SimulationOptions",
    "TeacherDataset",
    "build_dataset",
    "classification_metrics",
    "retrain",
    "run_dialog",
    "run_lifelong",
]
