"""Teacher queries next to its decision boundaries, around the beliefs of the dataset.

A scripted teacher can be asked about any belief, not only the ones a dialog visited
(DAgger queries the expert on states). A classifier reproduces a threshold only up to the
gap between the training points on either side of it, and the turns it gets wrong sit
within a few hundredths of one, or hinge on a previous act that few turns show
(docs/learning.md). So, around each training turn, the teacher is asked

- what it would do on the same belief after each other previous act (the one-hot block
  `a` of φ); every answer that differs from its act becomes a row;
- what it would do with one block of marginals moved a little toward one of its states;
  where its act changes along the way, the change is located by bisection and the two
  beliefs bracketing it become rows.

The teacher is a black box here: nothing in this module knows its rules or thresholds.
Each query row remembers the row it came from (`origin`), so cross-validation lets it
train a fold only when its origin trains that fold: a query is a near copy of its turn.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from ozmimic.learning.dataset import Labeler
from ozmimic.policy.features import feature_blocks

# The blocks of φ moved by default: the belief about the user's goals and last act in
# the current slice, what a wizard reads to decide (the executed act `a`, the history
# h and the observations o are left as they were).
DEFAULT_BLOCKS = ("g_more'", "g_quest'", "u_more'", "u_quest'")


class FeatureBelief:
    """A belief given by its feature vector φ, as a teacher reads it."""

    __slots__ = ("feature_names", "features")

    def __init__(self, features: NDArray[np.float64], feature_names: Sequence[str]) -> None:
        self.features = features
        self.feature_names = feature_names

    @property
    def marginals(self) -> dict[str, dict[str, float]]:
        out: dict[str, dict[str, float]] = {}
        for name, value in zip(self.feature_names, self.features, strict=True):
            variable, state = name.split("=", 1)
            out.setdefault(variable.removesuffix("'"), {})[state] = float(value)
        return out


@dataclass(frozen=True)
class QueryRows:
    """Query beliefs, the teacher's labels and the dataset row each was made from."""

    X: NDArray[np.float64]
    y: NDArray[np.str_]
    origin: NDArray[np.int64]

    def __len__(self) -> int:
        return int(self.y.size)

    @classmethod
    def empty(cls, n_features: int) -> QueryRows:
        return cls(
            X=np.zeros((0, n_features)),
            y=np.zeros(0, dtype=str),
            origin=np.zeros(0, dtype=np.int64),
        )


@dataclass(frozen=True)
class BoundaryQueries:
    """Ask the teacher next to its decision boundaries around given beliefs.

    `step` is how far a block is moved toward one of its states, as a share of the way
    to that state; `bisections` halvings then close in on where the teacher's act
    changes, so the two rows kept are step / 2**bisections apart. `other_previous_acts`
    also asks about the same belief after every other previous act: rules such as
    "never ask to repeat twice in a row" or "resume after an answer" hinge on the
    previous act alone, and the turns that show them are few.
    """

    teacher: Labeler
    feature_names: tuple[str, ...]
    blocks: tuple[str, ...] = DEFAULT_BLOCKS
    step: float = 0.1
    bisections: int = 4
    other_previous_acts: bool = True

    def _blocks(self) -> dict[str, NDArray[np.int64]]:
        found = feature_blocks(self.feature_names)
        missing = [b for b in (*self.blocks, "a") if b not in found]
        if missing:
            raise ValueError(f"no feature block {missing} in φ")
        return {b: np.asarray(idx, dtype=np.int64) for b, idx in found.items()}

    def _decide(self, X: NDArray[np.float64], previous: Sequence[str | None]) -> NDArray[np.str_]:
        batch = getattr(self.teacher, "decide_features", None)
        if batch is not None:
            labels = batch(X, self.feature_names, previous)
        else:
            names = list(self.feature_names)
            labels = [
                self.teacher.decide(FeatureBelief(x, names), p)  # type: ignore[arg-type]
                for x, p in zip(X, previous, strict=True)
            ]
        return np.asarray(labels, dtype=str)

    def query(self, X: NDArray[np.float64]) -> QueryRows:
        """Query rows around every row of `X` (raw φ, one belief per row).

        First turns (no previous act) are not queried.
        """
        X = np.asarray(X, dtype=np.float64)
        blocks = self._blocks()
        a_block = blocks["a"]
        acts = [self.feature_names[i].split("=", 1)[1] for i in a_block]
        has_previous = X[:, a_block].sum(axis=1) > 0
        sources = np.flatnonzero(has_previous)
        if sources.size == 0:
            return QueryRows.empty(X.shape[1])
        base = X[sources]
        previous = [acts[j] for j in base[:, a_block].argmax(axis=1)]
        label0 = self._decide(base, previous)
        parts: list[QueryRows] = []
        if self.other_previous_acts:
            # One row per source and answer: acts sharing a meaning (say, the three
            # answers to a question) would otherwise repeat the same row.
            answered = [{str(label)} for label in label0]
            for j, act in enumerate(acts):
                other = base.copy()
                other[:, a_block] = 0.0
                other[:, a_block[j]] = 1.0
                labels = self._decide(other, [act] * len(previous))
                keep = np.zeros(len(previous), dtype=bool)
                for r, label in enumerate(labels.tolist()):
                    if previous[r] != act and label not in answered[r]:
                        answered[r].add(label)
                        keep[r] = True
                parts.append(QueryRows(other[keep], labels[keep], sources[keep]))
        for name in self.blocks:
            idx = blocks[name]
            for state in range(idx.size):
                parts.append(self._bisect(base, sources, previous, label0, idx, state))
        return QueryRows(
            X=np.vstack([p.X for p in parts]),
            y=np.concatenate([p.y for p in parts]),
            origin=np.concatenate([p.origin for p in parts]).astype(np.int64),
        )

    def _bisect(
        self,
        base: NDArray[np.float64],
        sources: NDArray[np.int64],
        previous: list[str | None],
        label0: NDArray[np.str_],
        idx: NDArray[np.int64],
        state: int,
    ) -> QueryRows:
        """Move block `idx` toward `state`; bracket each change of the teacher's act."""
        towards = -base[:, idx]
        towards[:, state] += 1.0

        def moved(rows: NDArray[np.int64], t: NDArray[np.float64]) -> NDArray[np.float64]:
            x = base[rows].copy()
            x[:, idx] += t[:, None] * towards[rows]
            return x

        everyone = np.arange(base.shape[0])
        far_t = np.full(base.shape[0], self.step)
        far_label = self._decide(moved(everyone, far_t), previous)
        rows = np.flatnonzero(far_label != label0)
        if rows.size == 0:
            return QueryRows.empty(base.shape[1])
        near_t, far_t, far_label = np.zeros(rows.size), far_t[rows], far_label[rows]
        prev_rows = [previous[r] for r in rows]
        for _ in range(self.bisections):
            mid = (near_t + far_t) / 2
            label = self._decide(moved(rows, mid), prev_rows)
            same = label == label0[rows]
            near_t = np.where(same, mid, near_t)
            far_t = np.where(same, far_t, mid)
            far_label = np.where(same, far_label, label)
        # Interleaved: each row on the teacher's side of the change, then its partner.
        pairs = np.stack([moved(rows, near_t), moved(rows, far_t)], axis=1)
        return QueryRows(
            X=pairs.reshape(-1, base.shape[1]),
            y=np.stack([label0[rows], far_label], axis=1).reshape(-1),
            origin=np.repeat(sources[rows], 2).astype(np.int64),
        )
