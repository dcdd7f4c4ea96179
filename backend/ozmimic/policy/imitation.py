"""The learned policy π̂: a classifier from the feature vector φ(b) to the teacher's act."""

from __future__ import annotations

import time
import warnings
from collections.abc import Sequence
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.optimize import minimize_scalar
from sklearn.model_selection import StratifiedGroupKFold, StratifiedKFold

from ozmimic.policy.compiled import (
    PROBABILITY_FLOOR,
    Array,
    CompiledModel,
    ConstantModel,
    LinearModel,
    TemperedModel,
    model_from_dict,
    softmax,
)
from ozmimic.policy.estimators import ABSENT_SCORE, AUTO_CANDIDATES, FITTERS, IntArray
from ozmimic.policy.features import DerivedFeatures

FORMAT_VERSION = 1


def stratified_folds(
    y: IntArray, max_folds: int, random_state: int
) -> list[tuple[IntArray, IntArray]]:
    """Stratified folds, as many as the data allows (up to `max_folds`); [] if < 2.

    A class with fewer examples than folds simply misses from some training folds;
    the fold's model then gives it probability 0 (it can never predict what it never saw).
    """
    n_folds = min(max_folds, y.size // 2)
    if n_folds < 2:
        return []
    counts = np.bincount(y)
    if counts[counts > 0].max() < n_folds:
        return []
    splitter = StratifiedKFold(n_splits=n_folds, shuffle=True, random_state=random_state)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)  # "least populated class" warning
        return [(tr.astype(np.int64), te.astype(np.int64)) for tr, te in splitter.split(y, y)]


def grouped_stratified_folds(
    y: IntArray, groups: ArrayLike, max_folds: int, random_state: int
) -> list[tuple[IntArray, IntArray]]:
    """Folds that keep each group (e.g. all turns of one dialog) together, with the acts'
    proportions as even across folds as whole groups allow; [] if < 2 folds are possible.

    Turns of one dialog share the user, the recogniser's noise and the belief trajectory,
    so scoring a turn with a model trained on its neighbours overstates how well the
    policy does on a *new* dialog. Up to `max_folds` folds, at most one per group.
    """
    group_ids = np.unique(np.asarray(groups), return_inverse=True)[1].astype(np.int64)
    if group_ids.size != y.size:
        raise ValueError("need one group per sample")
    n_folds = min(max_folds, int(group_ids.max()) + 1 if group_ids.size else 0)
    if n_folds < 2:
        return []
    splitter = StratifiedGroupKFold(n_splits=n_folds, shuffle=True, random_state=random_state)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)  # "least populated class" warning
        folds = [
            (tr.astype(np.int64), te.astype(np.int64)) for tr, te in splitter.split(y, y, group_ids)
        ]
    return [(tr, te) for tr, te in folds if te.size and tr.size]


def out_of_fold(
    estimator: str,
    X: Array,
    y: IntArray,
    n_classes: int,
    folds: Sequence[tuple[IntArray, IntArray]],
    random_state: int,
) -> tuple[Array, Array | None]:
    """Out-of-fold class probabilities (and raw linear scores, for calibration)."""
    proba = np.zeros((y.size, n_classes))
    scores = np.full((y.size, n_classes), ABSENT_SCORE) if estimator == "linear_svm" else None
    fitter = FITTERS[estimator]
    for train, test in folds:
        present = np.unique(y[train])
        remap = np.full(n_classes, -1, dtype=np.int64)
        remap[present] = np.arange(present.size)
        model = fitter(X[train], remap[y[train]], present.size, random_state)
        proba[np.ix_(test, present)] = model.predict_proba(X[test])
        if scores is not None and isinstance(model, LinearModel):
            scores[np.ix_(test, present)] = model.decision_function(X[test])
    return proba, scores


def training_rows(
    train: IntArray, always: IntArray, tied: IntArray, origin: IntArray, n_rows: int
) -> IntArray:
    """A fold's training rows: its own, the `always` rows, and each `tied` row whose
    `origin` (a row index) is among its own — a row derived from a turn (a teacher query
    next to it) must not train the fold that scores that turn."""
    in_fold = np.zeros(n_rows, dtype=bool)
    in_fold[train] = True
    joined = tied[in_fold[origin]] if tied.size else tied
    return np.concatenate([train, always, joined]).astype(np.int64)


def fit_temperature(scores: Array, y: IntArray) -> float:
    """The softmax temperature minimising the log loss of out-of-fold SVM scores."""

    def nll(log_t: float) -> float:
        p = softmax(scores / np.exp(log_t))
        return float(-np.mean(np.log(np.clip(p[np.arange(y.size), y], 1e-12, None))))

    res = minimize_scalar(nll, bounds=(-6.0, 4.0), method="bounded")
    return float(np.exp(res.x))


class ImitationPolicy:
    """Imitates a teacher: maps the feature vector φ(b) to a dialog act.

    `estimator` is ``"linear_svm"`` (the paper's), ``"decision_tree"``,
    ``"gradient_boosting"``, or ``"auto"``: choose among `candidates` by the accuracy of
    stratified `cv`-fold cross-validation (ties go to the earlier candidate; macro-F1
    was tried and is too noisy with acts of a dozen examples). Probabilities
    are calibrated (temperature-scaled SVM scores; smoothed leaf frequencies; boosting's
    softmax). Only acts present in the training labels can ever be predicted; a single-act
    dataset gives a constant policy. `derived` adds features computed from φ (see
    `policy.features`; built by `derived_features_for`). The fitted state is plain
    arrays (`to_dict`).
    """

    def __init__(
        self,
        estimator: str = "auto",
        random_state: int = 0,
        cv: int = 3,
        candidates: Sequence[str] = AUTO_CANDIDATES,
        derived: DerivedFeatures | None = None,
        calibrate: bool = False,
    ) -> None:
        self.estimator = estimator
        self.random_state = random_state
        self.cv = cv
        self.candidates = tuple(candidates)
        self.derived = derived
        self.calibrate = calibrate

    def _design(self, X: Array) -> Array:
        return X if self.derived is None else self.derived.transform(X)

    # -- fitting -------------------------------------------------------------------------
    def fit(
        self,
        X: ArrayLike,
        y: Sequence[str] | NDArray[Any],
        train_only: ArrayLike | None = None,
        origin: ArrayLike | None = None,
        groups: ArrayLike | None = None,
    ) -> ImitationPolicy:
        """Fit on features `X` (n, d) and teacher acts `y` (n,); returns self.

        With `groups` (one per row, e.g. the dialog of each turn) the model-selection
        folds keep a group together, so each candidate is scored on dialogs it never
        saw a turn of. With `calibrate`, every estimator's probabilities (not only the
        SVM's scores) get the temperature that minimises the out-of-fold log loss.

        Rows flagged in `train_only` (e.g. dialogs sampled from the model) are used for
        training in every cross-validation fold but never scored: `cv_scores_` and
        `cv_predictions_` (aligned with `cv_rows_`) concern the other rows only. A
        train-only row whose `origin` is a row index (≥ 0; −1: none) trains only the
        folds that row trains (queries made next to a turn, `learning.queries`).
        """
        started = time.perf_counter()
        X_arr = np.asarray(X, dtype=np.float64)
        labels = np.asarray([str(v) for v in y])
        if X_arr.ndim != 2 or X_arr.shape[0] != labels.size or labels.size == 0:
            raise ValueError(
                f"need X of shape (n, d) and n labels; got {X_arr.shape}, {labels.size}"
            )
        self.classes_, y_idx = np.unique(labels, return_inverse=True)
        y_idx = y_idx.astype(np.int64)
        self.n_features_in_ = X_arr.shape[1]
        X_arr = self._design(X_arr)
        k = self.classes_.size
        self.cv_scores_: dict[str, float] = {}
        self.cv_predictions_: IntArray | None = None
        extra = (
            np.zeros(labels.size, dtype=bool)
            if train_only is None
            else np.asarray(train_only, dtype=bool)
        )
        if extra.shape != (labels.size,):
            raise ValueError("train_only needs one flag per row")
        origins = (
            np.full(labels.size, -1, dtype=np.int64)
            if origin is None
            else np.asarray(origin, dtype=np.int64)
        )
        if origins.shape != (labels.size,):
            raise ValueError("origin needs one entry per row")
        if np.any((origins >= 0) & ~extra):
            raise ValueError("only train_only rows can have an origin")
        self.cv_rows_: IntArray = np.flatnonzero(~extra).astype(np.int64)
        if k == 1:
            self.estimator_ = "constant"
            self.model_: CompiledModel = ConstantModel()
            self.fit_seconds_ = time.perf_counter() - started
            return self

        names = list(self.candidates) if self.estimator == "auto" else [self.estimator]
        unknown = [n for n in names if n not in FITTERS]
        if unknown:
            raise ValueError(f"unknown estimator(s) {unknown}; choose from {sorted(FITTERS)}")
        rows = self.cv_rows_
        always = np.flatnonzero(extra & (origins < 0)).astype(np.int64)
        tied = np.flatnonzero(origins >= 0).astype(np.int64)
        if groups is None:
            base_folds = stratified_folds(y_idx[rows], self.cv, self.random_state)
        else:
            group_arr = np.asarray(groups)
            if group_arr.shape != (labels.size,):
                raise ValueError("groups needs one entry per row")
            base_folds = grouped_stratified_folds(
                y_idx[rows], group_arr[rows], self.cv, self.random_state
            )
        folds = [
            (training_rows(rows[tr], always, tied, origins[tied], labels.size), rows[te])
            for tr, te in base_folds
        ]
        best: tuple[float, str, Array, Array | None] | None = None
        for name in names:
            if not folds:
                best = best or (float("nan"), name, np.zeros((0, k)), None)
                continue
            proba, scores = out_of_fold(name, X_arr, y_idx, k, folds, self.random_state)
            proba = proba[rows]
            scores = None if scores is None else scores[rows]
            score = float(np.mean(proba.argmax(axis=1) == y_idx[rows]))
            self.cv_scores_[name] = score
            if best is None or score > best[0]:
                best = (score, name, proba, scores)
        assert best is not None
        _, chosen, oof_proba, oof_scores = best
        self.estimator_ = chosen
        model = FITTERS[chosen](X_arr, y_idx, k, self.random_state)
        if isinstance(model, LinearModel) and oof_scores is not None:
            temperature = fit_temperature(oof_scores, y_idx[rows])
            model = LinearModel(model.coef, model.intercept, temperature)
        elif self.calibrate and folds and not isinstance(model, ConstantModel | TemperedModel):
            # Forest leaves trained on a few dozen dialogs are over-sure of their
            # majority; one temperature on the log-probabilities fixes most of it.
            logp = np.log(np.clip(oof_proba, PROBABILITY_FLOOR, None))
            model = TemperedModel(model, fit_temperature(logp, y_idx[rows]))
        self.model_ = model
        if folds:
            self.cv_predictions_ = oof_proba.argmax(axis=1).astype(np.int64)
        self.fit_seconds_ = time.perf_counter() - started
        return self

    # -- prediction ----------------------------------------------------------------------
    def _check(self, X: ArrayLike) -> Array:
        X_arr = np.asarray(X, dtype=np.float64)
        if X_arr.ndim == 1:
            X_arr = X_arr[None, :]
        if X_arr.shape[1] != self.n_features_in_:
            raise ValueError(f"expected {self.n_features_in_} features, got {X_arr.shape[1]}")
        return X_arr

    def predict_proba(self, X: ArrayLike) -> Array:
        """Calibrated probability of each act in `classes_`, one row per sample."""
        return self.model_.predict_proba(self._design(self._check(X)))

    def predict(self, X: ArrayLike) -> NDArray[np.str_]:
        """The most probable act per sample."""
        out: NDArray[np.str_] = self.classes_[self.predict_proba(X).argmax(axis=1)]
        return out

    def rank(self, x: ArrayLike, k: int = 3) -> list[tuple[str, float]]:
        """The `k` most probable acts for one feature vector, best first."""
        p = self.predict_proba(x)[0]
        order = np.argsort(-p, kind="stable")[:k]
        return [(str(self.classes_[i]), float(p[i])) for i in order]

    # -- persistence ---------------------------------------------------------------------
    def to_dict(self) -> dict[str, Any]:
        """JSON-safe fitted state (plain lists and numbers; no pickle)."""
        return {
            "format": FORMAT_VERSION,
            "estimator": self.estimator,
            "random_state": self.random_state,
            "cv": self.cv,
            "candidates": list(self.candidates),
            "calibrate": self.calibrate,
            "estimator_": self.estimator_,
            "classes": [str(c) for c in self.classes_],
            "n_features": int(self.n_features_in_),
            "derived": None if self.derived is None else self.derived.to_dict(),
            "cv_scores": dict(self.cv_scores_),
            "model": self.model_.to_dict(),
        }

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> ImitationPolicy:
        """Rebuild a fitted policy saved by `to_dict`."""
        if d.get("format") != FORMAT_VERSION:
            raise ValueError(f"unsupported policy format {d.get('format')!r}")
        policy = cls(
            estimator=d["estimator"],
            random_state=int(d["random_state"]),
            cv=int(d["cv"]),
            candidates=d["candidates"],
            derived=None if d.get("derived") is None else DerivedFeatures.from_dict(d["derived"]),
            calibrate=bool(d.get("calibrate", False)),
        )
        policy.classes_ = np.asarray(d["classes"])
        policy.n_features_in_ = int(d["n_features"])
        policy.estimator_ = d["estimator_"]
        policy.cv_scores_ = {str(k): float(v) for k, v in d["cv_scores"].items()}
        policy.cv_predictions_ = None
        policy.cv_rows_ = np.zeros(0, dtype=np.int64)
        policy.model_ = model_from_dict(d["model"])
        policy.fit_seconds_ = 0.0
        return policy
