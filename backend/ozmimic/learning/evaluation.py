"""Measuring a policy on data it was not trained on."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ozmimic.learning.retrain import classification_metrics
from ozmimic.policy import ImitationPolicy
from ozmimic.policy.estimators import FITTERS
from ozmimic.policy.imitation import (
    grouped_stratified_folds,
    out_of_fold,
    stratified_folds,
    training_rows,
)


def cross_validated_metrics(
    policy: ImitationPolicy,
    X: NDArray[np.float64],
    y: Sequence[str] | NDArray[np.str_],
    folds: int = 10,
    random_state: int = 0,
    extra: tuple[NDArray[np.float64], NDArray[np.str_]] | None = None,
    groups: Sequence[int] | NDArray[np.int64] | None = None,
    extra_origin: Sequence[int] | NDArray[np.int64] | None = None,
) -> dict[str, Any] | None:
    """Per-act precision/recall of `policy`'s estimator by stratified k-fold CV.

    The estimator family the policy chose (and its derived features) is refitted on
    each training fold and scored on the held-out fold, so no prediction comes from a
    model that saw the point. With `groups` (one per row of `X`, e.g. the dialog each
    turn came from) a group is never split between training and test folds, so every
    turn is scored by a model that saw no turn of its dialog (stratified by act as far
    as whole groups allow). `extra` rows (X, y) join every training fold and are never
    scored, except those whose `extra_origin` is a row of `X` (≥ 0): they train only
    the folds that row trains (teacher queries made next to it). None when the data is
    too small to split.
    """
    labels = np.asarray([str(v) for v in y])
    n = labels.size
    design = np.asarray(X, dtype=np.float64)
    if extra is not None and len(extra[1]):
        design = np.vstack([design, np.asarray(extra[0], dtype=np.float64)])
        all_labels = np.concatenate([labels, np.asarray([str(v) for v in extra[1]])])
    else:
        all_labels = labels
    classes, y_idx = np.unique(all_labels, return_inverse=True)
    y_idx = y_idx.astype(np.int64)
    if classes.size == 1 or policy.estimator_ not in FITTERS:
        return None
    n_extra = all_labels.size - n
    origin = (
        np.full(n_extra, -1, dtype=np.int64)
        if extra_origin is None
        else np.asarray(extra_origin, dtype=np.int64)
    )
    if origin.shape != (n_extra,):
        raise ValueError("extra_origin needs one entry per extra row")
    always = n + np.flatnonzero(origin < 0).astype(np.int64)
    tied = n + np.flatnonzero(origin >= 0).astype(np.int64)
    full_origin = np.concatenate([np.full(n, -1, dtype=np.int64), origin])
    if groups is None:
        base = stratified_folds(y_idx[:n], folds, random_state)
    else:
        base = grouped_stratified_folds(y_idx[:n], np.asarray(groups), folds, random_state)
    splits = [
        (training_rows(tr, always, tied, full_origin[tied], all_labels.size), te) for tr, te in base
    ]
    if not splits:
        return None
    if policy.derived is not None:
        design = policy.derived.transform(design)
    proba, _ = out_of_fold(
        policy.estimator_, design, y_idx, classes.size, splits, policy.random_state
    )
    predicted = classes[proba[:n].argmax(axis=1)]
    present = [str(c) for c in np.unique(labels)]
    return classification_metrics(labels, predicted, present)


def reliability(
    policy: ImitationPolicy,
    X: NDArray[np.float64],
    y: Sequence[str] | NDArray[np.str_],
    bins: int = 10,
) -> dict[str, Any] | None:
    """How far the confidence of the top suggestion is from how often it is right.

    Returns the expected calibration error (the turn-weighted mean |accuracy − confidence|
    over equal-width confidence bins) and the bins themselves (the reliability curve);
    None without data. Measured on turns the policy did not train on, it says whether
    "92%" beside a suggestion means the wizard picks it 92% of the time.
    """
    labels = np.asarray([str(v) for v in y])
    if labels.size == 0:
        return None
    proba = policy.predict_proba(np.asarray(X, dtype=np.float64))
    confidence = proba.max(axis=1)
    correct = policy.classes_[proba.argmax(axis=1)] == labels
    edges = np.linspace(0.0, 1.0, bins + 1)
    which = np.clip(np.searchsorted(edges, confidence, side="right") - 1, 0, bins - 1)
    rows = []
    ece = 0.0
    for b in range(bins):
        inside = which == b
        count = int(inside.sum())
        if count == 0:
            continue
        mean_conf = float(confidence[inside].mean())
        accuracy = float(correct[inside].mean())
        ece += count / labels.size * abs(accuracy - mean_conf)
        rows.append(
            {
                "low": float(edges[b]),
                "high": float(edges[b + 1]),
                "turns": count,
                "confidence": mean_conf,
                "accuracy": accuracy,
            }
        )
    return {"ece": float(ece), "turns": int(labels.size), "bins": rows}
