"""Fitted classifiers reduced to plain arrays: evaluated with numpy, saved as JSON.

A fitted policy is always *evaluated* from this compiled form, both right after `fit` and
after `from_dict`, so a save/load round trip gives bit-identical predictions by
construction, and no scikit-learn object (or pickle) is ever stored.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property
from typing import Any

import numpy as np
from numpy.typing import NDArray

Array = NDArray[np.float64]


def softmax(scores: Array) -> Array:
    """Row-wise softmax, stable for large scores."""
    shifted = scores - scores.max(axis=1, keepdims=True)
    exp = np.exp(shifted)
    out: Array = exp / exp.sum(axis=1, keepdims=True)
    return out


@dataclass(frozen=True)
class ConstantModel:
    """The policy of a dataset with a single act: always that act (probability 1)."""

    n_classes: int = 1

    def predict_proba(self, X: Array) -> Array:
        return np.ones((X.shape[0], 1))

    def to_dict(self) -> dict[str, Any]:
        return {"kind": "constant"}


@dataclass(frozen=True)
class LinearModel:
    """A linear multi-class scorer (one-vs-rest SVM) with temperature-scaled softmax.

    `coef` has one row per class. The temperature is fitted on cross-validated
    decision values, so the probabilities are calibrated without changing the argmax.
    """

    coef: Array
    intercept: Array
    temperature: float

    def decision_function(self, X: Array) -> Array:
        scores: Array = X @ self.coef.T + self.intercept
        return scores

    def predict_proba(self, X: Array) -> Array:
        return softmax(self.decision_function(X) / self.temperature)

    def to_dict(self) -> dict[str, Any]:
        return {
            "kind": "linear",
            "coef": self.coef.tolist(),
            "intercept": self.intercept.tolist(),
            "temperature": float(self.temperature),
        }

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> LinearModel:
        return cls(
            coef=np.asarray(d["coef"], dtype=np.float64),
            intercept=np.asarray(d["intercept"], dtype=np.float64),
            temperature=float(d["temperature"]),
        )


@dataclass(frozen=True)
class Tree:
    """One binary decision tree: `x[feature] <= threshold` goes left; leaves carry values."""

    left: NDArray[np.int64]
    right: NDArray[np.int64]
    feature: NDArray[np.int64]
    threshold: Array
    value: Array  # (n_nodes, n_outputs); only leaf rows are used

    @cached_property
    def _lists(self) -> tuple[list[int], list[int], list[int], list[float]]:
        return (
            self.left.tolist(),
            self.right.tolist(),
            self.feature.tolist(),
            self.threshold.tolist(),
        )

    def leaves(self, X: Array) -> NDArray[np.int64]:
        """Index of the leaf each row of X falls into (vectorised level by level)."""
        if X.shape[0] == 1:
            # One row (a suggestion per turn): a plain walk is ~30x faster than numpy
            # calls per level, and makes the same float64 comparisons.
            left, right, feature, threshold = self._lists
            row = X[0].tolist()
            at = 0
            while left[at] >= 0:
                at = left[at] if row[feature[at]] <= threshold[at] else right[at]
            return np.array([at], dtype=np.int64)
        node = np.zeros(X.shape[0], dtype=np.int64)
        rows = np.arange(X.shape[0])
        active = self.left[node] >= 0
        while active.any():
            idx = rows[active]
            cur = node[idx]
            go_left = X[idx, self.feature[cur]] <= self.threshold[cur]
            node[idx] = np.where(go_left, self.left[cur], self.right[cur])
            active = self.left[node] >= 0
        return node

    def to_dict(self) -> dict[str, Any]:
        return {
            "left": self.left.tolist(),
            "right": self.right.tolist(),
            "feature": self.feature.tolist(),
            "threshold": self.threshold.tolist(),
            "value": self.value.tolist(),
        }

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> Tree:
        return cls(
            left=np.asarray(d["left"], dtype=np.int64),
            right=np.asarray(d["right"], dtype=np.int64),
            feature=np.asarray(d["feature"], dtype=np.int64),
            threshold=np.asarray(d["threshold"], dtype=np.float64),
            value=np.asarray(d["value"], dtype=np.float64),
        )


@dataclass(frozen=True)
class TreeProbabilityModel:
    """A single classification tree whose leaves hold smoothed class frequencies.

    scikit-learn evaluates its trees in float32, so inputs are rounded the same way.
    """

    tree: Tree

    def predict_proba(self, X: Array) -> Array:
        X32 = X.astype(np.float32).astype(np.float64)
        proba: Array = self.tree.value[self.tree.leaves(X32)]
        return proba

    def to_dict(self) -> dict[str, Any]:
        return {"kind": "tree", "tree": self.tree.to_dict()}

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> TreeProbabilityModel:
        return cls(tree=Tree.from_dict(d["tree"]))


@dataclass(frozen=True)
class ForestModel:
    """A random forest: the mean of its trees' (smoothed) leaf class frequencies."""

    trees: tuple[Tree, ...]

    def predict_proba(self, X: Array) -> Array:
        X32 = X.astype(np.float32).astype(np.float64)
        total = np.zeros((X.shape[0], self.trees[0].value.shape[1]))
        for tree in self.trees:
            total += tree.value[tree.leaves(X32)]
        out: Array = total / len(self.trees)
        return out

    def to_dict(self) -> dict[str, Any]:
        return {"kind": "forest", "trees": [t.to_dict() for t in self.trees]}

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> ForestModel:
        return cls(trees=tuple(Tree.from_dict(t) for t in d["trees"]))


@dataclass(frozen=True)
class BoostedTreesModel:
    """Gradient-boosted regression trees on the logits (one tree per class per stage)."""

    baseline: Array  # (n_outputs,)
    stages: tuple[tuple[Tree, ...], ...]

    def raw(self, X: Array) -> Array:
        raw = np.tile(self.baseline, (X.shape[0], 1))
        for stage in self.stages:
            for k, tree in enumerate(stage):
                raw[:, k] += tree.value[tree.leaves(X), 0]
        return raw

    def predict_proba(self, X: Array) -> Array:
        raw = self.raw(X)
        if raw.shape[1] == 1:  # binary: one logit for the second class
            p1 = 1.0 / (1.0 + np.exp(-raw[:, 0]))
            return np.column_stack([1.0 - p1, p1])
        return softmax(raw)

    def to_dict(self) -> dict[str, Any]:
        return {
            "kind": "boosted_trees",
            "baseline": self.baseline.tolist(),
            "stages": [[t.to_dict() for t in stage] for stage in self.stages],
        }

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> BoostedTreesModel:
        return cls(
            baseline=np.asarray(d["baseline"], dtype=np.float64),
            stages=tuple(tuple(Tree.from_dict(t) for t in stage) for stage in d["stages"]),
        )


@dataclass(frozen=True)
class TemperedModel:
    """Another model's probabilities sharpened or flattened by a temperature:
    p ∝ p_inner^(1/T), T fitted on out-of-fold predictions (calibration)."""

    inner: LinearModel | TreeProbabilityModel | ForestModel | BoostedTreesModel
    temperature: float

    def predict_proba(self, X: Array) -> Array:
        logp = np.log(np.clip(self.inner.predict_proba(X), PROBABILITY_FLOOR, None))
        return softmax(logp / self.temperature)

    def to_dict(self) -> dict[str, Any]:
        return {"kind": "tempered", "temperature": self.temperature, "inner": self.inner.to_dict()}

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> TemperedModel:
        inner = model_from_dict(d["inner"])
        assert not isinstance(inner, ConstantModel | TemperedModel)
        return cls(inner=inner, temperature=float(d["temperature"]))


# Leaf frequencies can be exactly 0; a log needs a floor (1e-6 ≈ "never seen here").
PROBABILITY_FLOOR = 1e-6

CompiledModel = (
    ConstantModel
    | LinearModel
    | TreeProbabilityModel
    | ForestModel
    | BoostedTreesModel
    | TemperedModel
)


def model_from_dict(d: dict[str, Any]) -> CompiledModel:
    """Rebuild a compiled model from its JSON form."""
    kind = d["kind"]
    if kind == "constant":
        return ConstantModel()
    if kind == "linear":
        return LinearModel.from_dict(d)
    if kind == "tree":
        return TreeProbabilityModel.from_dict(d)
    if kind == "forest":
        return ForestModel.from_dict(d)
    if kind == "boosted_trees":
        return BoostedTreesModel.from_dict(d)
    if kind == "tempered":
        return TemperedModel.from_dict(d)
    raise ValueError(f"unknown compiled model kind {kind!r}")
