"""Fitting the candidate classifiers and compiling them to plain arrays.

Each `fit_*` function takes features and class indices `0..n_classes-1`, every one of
which occurs in `y` (cross-validation re-indexes a fold's classes before calling), and
returns a compiled model with one probability column per class.
"""

from __future__ import annotations

import warnings
from collections.abc import Callable

import numpy as np
from numpy.typing import NDArray
from sklearn.ensemble import HistGradientBoostingClassifier, RandomForestClassifier
from sklearn.exceptions import ConvergenceWarning
from sklearn.svm import LinearSVC
from sklearn.tree import DecisionTreeClassifier
from sklearn.utils.class_weight import compute_class_weight
from threadpoolctl import threadpool_limits

from ozmimic.policy.compiled import (
    Array,
    BoostedTreesModel,
    CompiledModel,
    ConstantModel,
    ForestModel,
    LinearModel,
    Tree,
    TreeProbabilityModel,
)

IntArray = NDArray[np.int64]
Fitter = Callable[[Array, IntArray, int, int], CompiledModel]

# A class missing from a fold gets this score, i.e. probability ~0 after the softmax.
ABSENT_SCORE = -1e6
# Laplace-style smoothing of leaf frequencies: a pure leaf of n samples gives
# (n + a/K) / (n + a) rather than a hard 1.0, so rankings stay meaningful.
LEAF_SMOOTHING = 1.0


def fit_linear_svm(
    X: Array, y: IntArray, n_classes: int, random_state: int, C: float = 1.0
) -> CompiledModel:
    """The paper's classifier: a one-vs-rest linear SVM with balanced class weights."""
    present = np.unique(y)
    if present.size == 1:
        coef = np.zeros((n_classes, X.shape[1]))
        intercept = np.full(n_classes, ABSENT_SCORE)
        intercept[present[0]] = 0.0
        return LinearModel(coef, intercept, 1.0)
    svm = LinearSVC(C=C, class_weight="balanced", max_iter=5000, random_state=random_state)
    with warnings.catch_warnings():
        # A non-converged SVM is still a usable (if suboptimal) candidate; CV judges it.
        warnings.simplefilter("ignore", ConvergenceWarning)
        svm.fit(X, y)
    w = svm.coef_
    b = svm.intercept_
    if present.size == 2:  # scikit-learn returns one hyperplane for two classes
        w = np.vstack([-w[0] / 2.0, w[0] / 2.0])
        b = np.array([-b[0] / 2.0, b[0] / 2.0])
    coef = np.zeros((n_classes, X.shape[1]))
    intercept = np.full(n_classes, ABSENT_SCORE)
    coef[present] = w
    intercept[present] = b
    return LinearModel(coef, intercept, 1.0)


def _compile_sklearn_tree(
    estimator: DecisionTreeClassifier, n_classes: int, class_weights: Array
) -> TreeProbabilityModel:
    return TreeProbabilityModel(_compile_tree(estimator, n_classes, class_weights))


def _compile_tree(estimator: DecisionTreeClassifier, n_classes: int, class_weights: Array) -> Tree:
    t = estimator.tree_
    n_node = t.n_node_samples[:, None].astype(np.float64)
    present = estimator.classes_.astype(np.int64)
    # Leaf probabilities from the *unweighted* class counts, so that class weights shape
    # the splits without distorting the calibration (the weighted fractions are
    # re-weighted back by the class weights).
    counts = t.value[:, 0, :] / class_weights
    counts = counts / counts.sum(axis=1, keepdims=True) * n_node
    full = np.zeros((t.node_count, n_classes))
    full[:, present] = counts
    smoothed = (full + LEAF_SMOOTHING / n_classes) / (n_node + LEAF_SMOOTHING)
    return Tree(
        left=t.children_left.astype(np.int64),
        right=t.children_right.astype(np.int64),
        feature=np.where(t.feature >= 0, t.feature, 0).astype(np.int64),
        threshold=t.threshold.astype(np.float64),
        value=smoothed,
    )


def fit_decision_tree(
    X: Array, y: IntArray, n_classes: int, random_state: int, min_samples_leaf: int = 1
) -> CompiledModel:
    """A CART tree: the teachers' rules are axis-aligned thresholds, which it fits exactly."""
    # Balanced weights: the rare acts (ask_repeat, resume_present) get their own splits
    # on the features that define them rather than whatever isolates a handful of points.
    tree = DecisionTreeClassifier(
        min_samples_leaf=min_samples_leaf, class_weight="balanced", random_state=random_state
    )
    tree.fit(X, y)
    weights = compute_class_weight("balanced", classes=tree.classes_, y=y)
    return _compile_sklearn_tree(tree, n_classes, weights)


def fit_random_forest(
    X: Array, y: IntArray, n_classes: int, random_state: int, n_estimators: int = 10
) -> CompiledModel:
    """A small random forest: averaging trees grown on bootstrap samples and half the
    features smooths the single tree's boundaries where the teacher's thresholds are
    sparsely sampled (rare acts)."""
    forest = RandomForestClassifier(
        n_estimators=n_estimators, max_features=0.5, random_state=random_state, n_jobs=1
    )
    forest.fit(X, y)
    ones = np.ones(forest.classes_.size)
    return ForestModel(tuple(_compile_tree(t, n_classes, ones) for t in forest.estimators_))


# Histogram gradient boosting's settings. Its leaf values are Newton steps, -G/(H + λ):
# with λ = 0 (scikit-learn's default) a leaf holding a few examples of an act the model
# gives probability ~0 has H ≈ 0 and a value in the hundreds or thousands, and the
# logits diverge. That happens here: acts with fewer examples than a leaf's minimum (20)
# share leaves with others, the first step overshoots, and the next ones explode; on
# the experiment's datasets training accuracy fell to ~0.6 after 40 iterations. λ = 1
# (XGBoost's default) bounds every step and training accuracy is 1.0.
HGB_SETTINGS: dict[str, float] = {
    "learning_rate": 0.2,
    "max_leaf_nodes": 15,
    "l2_regularization": 1.0,
}


def hist_gradient_boosting(random_state: int, max_iter: int = 40) -> HistGradientBoostingClassifier:
    """The unfitted scikit-learn estimator `fit_gradient_boosting` uses."""
    return HistGradientBoostingClassifier(
        max_iter=max_iter, early_stopping=False, random_state=random_state, **HGB_SETTINGS
    )


def _compile_hgb_predictor(nodes: np.ndarray) -> Tree:
    # Numerical splits only (φ has no categorical features); `x <= num_threshold` goes
    # left, as in scikit-learn's predictor. Missing values are not handled: φ is finite.
    leaf = nodes["is_leaf"].astype(bool)
    return Tree(
        left=np.where(leaf, -1, nodes["left"].astype(np.int64)),
        right=np.where(leaf, -1, nodes["right"].astype(np.int64)),
        feature=nodes["feature_idx"].astype(np.int64),
        threshold=nodes["num_threshold"].astype(np.float64),
        value=nodes["value"].astype(np.float64)[:, None],
    )


def compile_hist_gradient_boosting(hgb: HistGradientBoostingClassifier) -> BoostedTreesModel:
    """A fitted `HistGradientBoostingClassifier` as plain arrays (same probabilities)."""
    if any(p.nodes["is_categorical"].any() for stage in hgb._predictors for p in stage):
        raise ValueError("categorical splits are not supported")
    stages = tuple(
        tuple(_compile_hgb_predictor(p.nodes) for p in stage) for stage in hgb._predictors
    )
    baseline = np.asarray(hgb._baseline_prediction, dtype=np.float64).ravel()
    return BoostedTreesModel(baseline=baseline, stages=stages)


def fit_gradient_boosting(
    X: Array, y: IntArray, n_classes: int, random_state: int, max_iter: int = 40
) -> CompiledModel:
    """Histogram gradient boosting (small: it is the costliest candidate)."""
    if np.unique(y).size == 1:
        return fit_linear_svm(X, y, n_classes, random_state)
    hgb = hist_gradient_boosting(random_state, max_iter)
    # OpenMP threads only contend on small data (and spin badly on a busy machine).
    with threadpool_limits(limits=1, user_api="openmp"):
        hgb.fit(X, y)
    return compile_hist_gradient_boosting(hgb)


FITTERS: dict[str, Fitter] = {
    "linear_svm": fit_linear_svm,
    "decision_tree": fit_decision_tree,
    "random_forest": fit_random_forest,
    "gradient_boosting": fit_gradient_boosting,
}

# What `estimator="auto"` chooses between by cross-validation. Gradient boosting is
# available by name but left out of the default grid: it costs ~0.5 s per fit on a
# window's ~4000 turns (the tree ~0.07 s), and as a candidate in the experiment it did
# not meet the Table 3 check more often (docs/learning.md).
AUTO_CANDIDATES: tuple[str, ...] = ("linear_svm", "decision_tree")


def constant_model() -> CompiledModel:
    """The model of a single-act dataset."""
    return ConstantModel()
