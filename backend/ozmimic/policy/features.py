"""Features the classifier derives from φ before learning.

φ = [P(a), P(g), P(h), P(g'), P(u'), P(h'), P(o')] holds one block of marginals per
variable. Two derived quantities make a wizard's typical rules axis-aligned, so a tree
(or a linear model) needs one split where it would otherwise need several:

- the *confidence* of each multi-valued block, max_s P(v = s): "the user said something,
  but I cannot tell what" is max P(u') < 0.5, a conjunction of four thresholds in φ;
- the *summary act* of the previous act, Σ P(a = x) over the dialog acts x sharing a
  summary act: "after answering any question" is one feature instead of three.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ozmimic.domain import Domain
from ozmimic.policy.compiled import Array


@dataclass(frozen=True)
class DerivedFeatures:
    """Index lists into φ: each `max_blocks` entry adds a max, each `sum_groups` a sum."""

    max_blocks: tuple[tuple[int, ...], ...] = ()
    sum_groups: tuple[tuple[int, ...], ...] = ()
    names: tuple[str, ...] = field(default=())

    @property
    def n_derived(self) -> int:
        return len(self.max_blocks) + len(self.sum_groups)

    def transform(self, X: Array) -> Array:
        """φ followed by the derived columns."""
        if not self.n_derived:
            return X
        extra = [X[:, list(b)].max(axis=1) for b in self.max_blocks]
        extra += [X[:, list(g)].sum(axis=1) for g in self.sum_groups]
        out: Array = np.column_stack([X, *extra])
        return out

    def to_dict(self) -> dict[str, Any]:
        return {
            "max_blocks": [list(b) for b in self.max_blocks],
            "sum_groups": [list(g) for g in self.sum_groups],
            "names": list(self.names),
        }

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> DerivedFeatures:
        return cls(
            max_blocks=tuple(tuple(int(i) for i in b) for b in d["max_blocks"]),
            sum_groups=tuple(tuple(int(i) for i in g) for g in d["sum_groups"]),
            names=tuple(d.get("names", ())),
        )


def feature_blocks(feature_names: Sequence[str]) -> dict[str, list[int]]:
    """The columns of φ of each variable's block ("a=present" belongs to block "a")."""
    blocks: dict[str, list[int]] = {}
    for i, name in enumerate(feature_names):
        blocks.setdefault(name.split("=", 1)[0], []).append(i)
    return blocks


def derived_features_for(feature_names: Sequence[str], domain: Domain) -> DerivedFeatures:
    """Confidence of every block with 3+ states, and summary-act groups of `a`.

    `feature_names` are the tracker's ("a=present", "u_quest'=onTopic", …).
    """
    blocks = feature_blocks(feature_names)
    max_blocks = [(v, tuple(idx)) for v, idx in blocks.items() if v != "a" and len(idx) >= 3]
    groups: dict[str, list[int]] = {}
    for i in blocks.get("a", []):
        act = feature_names[i].split("=", 1)[1]
        groups.setdefault(domain.summary_name_of(act), []).append(i)
    sum_groups = [(s, tuple(idx)) for s, idx in groups.items() if len(idx) >= 2]
    names = [f"max {v}" for v, _ in max_blocks] + [f"a in {s}" for s, _ in sum_groups]
    return DerivedFeatures(
        max_blocks=tuple(idx for _, idx in max_blocks),
        sum_groups=tuple(idx for _, idx in sum_groups),
        names=tuple(names),
    )
