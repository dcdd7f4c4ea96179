"""One retraining step (Algorithm 1's body): θ by EM on the dialogs, then the classifier.

This is what both the simulation and the service run: the service calls
`retrain(dialogs, base_model, config)` on its recorded dialogs every E dialogs.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from sklearn.metrics import (
    accuracy_score,
    confusion_matrix,
    f1_score,
    precision_recall_fscore_support,
)

from ozmimic.belief import BeliefTracker, DialogModel
from ozmimic.learning.config import LearningConfig, Pairing, SimulationOptions
from ozmimic.learning.dataset import LabeledDialog, Labeler, TeacherDataset, build_dataset
from ozmimic.learning.queries import BoundaryQueries, QueryRows
from ozmimic.policy import ImitationPolicy
from ozmimic.policy.features import derived_features_for


class NotEnoughDataError(ValueError):
    """The dialogs hold no labeled turn to train a policy on."""


@dataclass
class RetrainConfig:
    """Settings of one retraining.

    - `learn_model`: re-estimate θ by EM (the *dynamic* variant); False keeps
      `base_model` (the *static* variant).
    - `horizon`: use only the last H dialogs (None: all given).
    - `relabel`: a scripted teacher that labels the rebuilt beliefs (simulation only;
      recorded labels are kept when None).
    - `em_*`: passed to `ParameterLearner`. By default θ is the MAP estimate under a
      Dirichlet prior of `em_prior_strength` pseudo-counts per CPD row centred on
      `em_anchor` (None: `base_model`), so rows the window rarely visits stay near the
      anchor instead of swinging to 0 or 1 (docs/learning.md); ``em_prior="current"``
      is the older, nearly maximum-likelihood EM. `estimator`, `cv`, `candidates`,
      `random_state`: passed to `ImitationPolicy`; `derived_features` adds the belief
      confidences and summary-act groups of `policy.features` to φ.
    - `augment`: given the new θ, extra labeled dialogs for the classifier only (e.g.
      dialogs sampled from θ with a scripted teacher, section 4 step 3); they are in
      every training fold and never scored, and EM does not see them.
    - `teacher_queries`: also ask `query_teacher` (else `relabel`; a scripted teacher)
      about beliefs next to its decision boundaries around every turn of `dialogs`
      (`learning.queries`); a query trains only the cross-validation folds its turn
      trains. `query_teacher` lets the queries be measured without relabelling.
    - `group_folds`, `calibrate`, `pairing`: see `LearningConfig`. The defaults here are
      the older experiment's; `from_learning(SERVICE_LEARNING)` is what the service runs.
    """

    learn_model: bool = True
    horizon: int | None = None
    em_max_iter: int = 30
    em_tol: float = 1e-4
    em_prior: str = "anchored"
    em_prior_strength: float = 10.0
    em_anchor: DialogModel | None = field(default=None, repr=False)
    estimator: str = "auto"
    cv: int = 3
    candidates: tuple[str, ...] | None = None
    random_state: int = 0
    derived_features: bool = True
    relabel: Labeler | None = field(default=None, repr=False)
    augment: Callable[[DialogModel], Sequence[LabeledDialog]] | None = field(
        default=None, repr=False
    )
    teacher_queries: bool = False
    query_teacher: Labeler | None = field(default=None, repr=False)
    group_folds: bool = False
    calibrate: bool = False
    pairing: Pairing = "rebuilt"

    @classmethod
    def from_learning(
        cls,
        learning: LearningConfig,
        simulation: SimulationOptions | None = None,
        **overrides: Any,
    ) -> RetrainConfig:
        """The settings of `learning` (plus a simulation's additions, if any)."""
        simulation = simulation or SimulationOptions()
        values: dict[str, Any] = {
            "learn_model": learning.learn_model,
            "em_max_iter": learning.em_max_iter,
            "em_prior": learning.em_prior,
            "em_prior_strength": learning.em_prior_strength,
            "cv": learning.cv,
            "candidates": learning.candidates,
            "derived_features": learning.derived_features,
            "group_folds": learning.group_folds,
            "calibrate": learning.calibrate,
            "pairing": learning.pairing,
            "relabel": simulation.relabel,
            "augment": simulation.augment,
            "teacher_queries": simulation.teacher_queries,
        }
        values.update(overrides)
        return cls(**values)


@dataclass
class RetrainResult:
    """The new θ, the new policy, and JSON-able metrics of the step."""

    model: DialogModel
    policy: ImitationPolicy
    metrics: dict[str, Any]
    dataset: TeacherDataset | None = field(default=None, repr=False)
    extra_dataset: TeacherDataset | None = field(default=None, repr=False)
    # Teacher queries; `origin` is the row of `dataset` each was made next to.
    queries: QueryRows | None = field(default=None, repr=False)


def classification_metrics(
    y_true: Sequence[str] | np.ndarray, y_pred: Sequence[str] | np.ndarray, labels: Sequence[str]
) -> dict[str, Any]:
    """Per-act precision/recall/support, confusion matrix (rows: truth), accuracy."""
    labels = list(labels)
    precision, recall, _, support = precision_recall_fscore_support(
        y_true, y_pred, labels=labels, zero_division=0
    )
    return {
        "labels": labels,
        "per_act": {
            act: {
                "precision": float(precision[i]),
                "recall": float(recall[i]),
                "support": int(support[i]),
            }
            for i, act in enumerate(labels)
        },
        "confusion_matrix": confusion_matrix(y_true, y_pred, labels=labels).tolist(),
        "accuracy": float(accuracy_score(y_true, y_pred)),
        "macro_f1": float(
            f1_score(y_true, y_pred, labels=labels, average="macro", zero_division=0)
        ),
    }


def learn_model(
    dialogs: Sequence[LabeledDialog], base_model: DialogModel, config: RetrainConfig
) -> tuple[DialogModel, dict[str, Any]]:
    """θ by EM from the dialogs' acts and evidence (labels play no part)."""
    from ozmimic.belief import ParameterLearner

    # A LabeledDialog is a DialogRecord (acts, evidence) as far as EM is concerned.
    records = list(dialogs)
    learner = ParameterLearner(
        max_iter=config.em_max_iter,
        tol=config.em_tol,
        prior_strength=config.em_prior_strength,
        prior=config.em_prior,
    ).fit(records, base_model, anchor=config.em_anchor)
    ll = [float(v) for v in learner.log_likelihood_]
    return learner.model_, {"em_iterations": len(ll), "em_log_likelihood": ll[-1] if ll else None}


def retrain(
    dialogs: Sequence[LabeledDialog], base_model: DialogModel, config: RetrainConfig | None = None
) -> RetrainResult:
    """Learn θ (unless static), rebuild φ for every turn, train and evaluate the policy.

    Metrics are measured on data the policy was not trained on: the out-of-fold
    predictions of the cross-validation that chose the estimator.
    """
    config = config or RetrainConfig()
    started = time.perf_counter()
    used = list(dialogs)[-config.horizon :] if config.horizon else list(dialogs)
    metrics: dict[str, Any] = {"n_dialogs": len(used)}
    if config.learn_model and used:
        model, em_metrics = learn_model(used, base_model, config)
        metrics.update(em_metrics)
    else:
        model = base_model
    em_done = time.perf_counter()
    tracker = BeliefTracker(model)
    dataset = build_dataset(tracker, used, relabel=config.relabel, pairing=config.pairing)
    features_done = time.perf_counter()
    if len(dataset) == 0:
        raise NotEnoughDataError(f"no labeled turn in {len(used)} dialogs")
    kwargs: dict[str, Any] = {}
    if config.candidates is not None:
        kwargs["candidates"] = config.candidates
    if config.derived_features:
        kwargs["derived"] = derived_features_for(tracker.feature_names, model.domain)
    extra = None
    X, y, train_only = dataset.X, dataset.y, np.zeros(len(dataset), dtype=bool)
    if config.augment is not None:
        extra = build_dataset(
            tracker, config.augment(model), relabel=config.relabel, pairing=config.pairing
        )
        X = np.vstack([X, extra.X])
        y = np.concatenate([y, extra.y])
        train_only = np.concatenate([train_only, np.ones(len(extra), dtype=bool)])
    augment_done = time.perf_counter()
    origin = np.full(y.size, -1, dtype=np.int64)
    queries = None
    if config.teacher_queries:
        asked = config.query_teacher or config.relabel
        if asked is None:
            raise ValueError("teacher_queries needs a scripted teacher (query_teacher or relabel)")
        queries = BoundaryQueries(asked, tuple(tracker.feature_names)).query(dataset.X)
        X = np.vstack([X, queries.X])
        y = np.concatenate([y, queries.y])
        train_only = np.concatenate([train_only, np.ones(len(queries), dtype=bool)])
        origin = np.concatenate([origin, queries.origin])
    queries_done = time.perf_counter()
    # Extra rows belong to no wizard dialog: each gets a group of its own (they are
    # train-only, so their group only keeps them apart from the scored dialogs).
    groups = None
    if config.group_folds:
        groups = np.concatenate(
            [dataset.dialog_index, len(used) + np.arange(y.size - len(dataset), dtype=np.int64)]
        )
    policy = ImitationPolicy(
        estimator=config.estimator,
        random_state=config.random_state,
        cv=config.cv,
        calibrate=config.calibrate,
        **kwargs,
    ).fit(X, y, train_only=train_only, origin=origin, groups=groups)
    fit_done = time.perf_counter()
    metrics.update(
        {
            "pairing": config.pairing,
            "grouped_folds": config.group_folds,
            "calibrated": config.calibrate,
            "n_examples": len(dataset),
            "n_extra_examples": 0 if extra is None else len(extra),
            "n_teacher_queries": 0 if queries is None else len(queries),
            "skipped_dialogs": dataset.skipped_dialogs,
            "estimator": policy.estimator_,
            "cv_scores": dict(policy.cv_scores_),
            "classes": [str(c) for c in policy.classes_],
        }
    )
    if policy.cv_predictions_ is not None:
        predicted = policy.classes_[policy.cv_predictions_]
        truth = dataset.y[policy.cv_rows_]
        cv = classification_metrics(truth, predicted, [str(c) for c in policy.classes_])
        metrics["cv"] = cv
        metrics["cross_validated_score"] = cv["macro_f1"]
        metrics["accuracy"] = cv["accuracy"]
    else:
        metrics["cv"] = None
        metrics["cross_validated_score"] = None
        metrics["accuracy"] = None
    metrics["timings"] = {
        "em_seconds": em_done - started,
        "features_seconds": features_done - em_done,
        "augment_seconds": augment_done - features_done,
        "queries_seconds": queries_done - augment_done,
        "fit_seconds": fit_done - queries_done,
        "total_seconds": time.perf_counter() - started,
    }
    return RetrainResult(
        model=model,
        policy=policy,
        metrics=metrics,
        dataset=dataset,
        extra_dataset=extra,
        queries=queries,
    )


def policy_accuracy(
    policy: ImitationPolicy, tracker: BeliefTracker, dialogs: Sequence[LabeledDialog]
) -> float:
    """Agreement of a policy on `tracker`'s beliefs with the dialogs' recorded labels."""
    data = build_dataset(tracker, dialogs)
    if len(data) == 0:
        return float("nan")
    return float(np.mean(policy.predict(data.X) == data.y))
