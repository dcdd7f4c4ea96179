"""Labeled dialogs and the teacher dataset D = {(φ(b_{t-1}), label_t)} built from them."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Protocol

import numpy as np
from numpy.typing import NDArray

from ozmimic.belief import BeliefTracker, Evidence, ImpossibleEvidenceError, Posterior


class Labeler(Protocol):
    """A teacher that can label any belief (a scripted teacher; a human cannot relabel)."""

    def decide(self, posterior: Posterior, previous_act: str | None) -> str: ...


@dataclass
class LabeledDialog:
    """One recorded dialog: executed acts a_1..a_T, evidence o_1..o_T, teacher labels.

    `labels[t]` is the act the teacher wanted at turn t+1 (None: unlabeled); `excluded[t]`
    removes a turn from the classifier's data (the dialog still counts for EM).
    `user_type` is only known in simulation.
    """

    acts: list[str]
    evidence: list[Evidence | None]
    labels: list[str | None]
    excluded: list[bool] = field(default_factory=list)
    user_type: str | None = None

    def __post_init__(self) -> None:
        if not self.excluded:
            self.excluded = [False] * len(self.acts)
        if not len(self.acts) == len(self.evidence) == len(self.labels) == len(self.excluded):
            raise ValueError(
                f"dialog lengths differ: {len(self.acts)} acts, {len(self.evidence)} evidence, "
                f"{len(self.labels)} labels, {len(self.excluded)} excluded flags"
            )

    def __len__(self) -> int:
        return len(self.acts)


@dataclass
class TeacherDataset:
    """Features and labels of every usable turn, and which dialog each came from."""

    X: NDArray[np.float64]
    y: NDArray[np.str_]
    dialog_index: NDArray[np.int64]
    skipped_dialogs: int = 0

    def __len__(self) -> int:
        return int(self.y.size)


def dialog_posteriors(tracker: BeliefTracker, dialog: LabeledDialog) -> list[Posterior]:
    """b_0 … b_T of a dialog under the tracker's model."""
    return tracker.filter(list(dialog.acts), list(dialog.evidence))


def build_dataset(
    tracker: BeliefTracker,
    dialogs: Sequence[LabeledDialog],
    relabel: Labeler | None = None,
) -> TeacherDataset:
    """Filter every dialog with the tracker's θ and pair φ(b_{t-1}) with label_t.

    With `relabel`, labels are the teacher's decisions on the *rebuilt* beliefs: D is a
    set of pairs (b, π*(b)), so when b changes with θ the label must follow (only a
    scripted teacher can do that). Without it, the recorded labels are kept. A dialog
    whose evidence is impossible under θ is skipped and counted.
    """
    rows: list[np.ndarray] = []
    labels: list[str] = []
    index: list[int] = []
    skipped = 0
    for i, dialog in enumerate(dialogs):
        try:
            posts = dialog_posteriors(tracker, dialog)
        except ImpossibleEvidenceError:
            skipped += 1
            continue
        for t in range(len(dialog)):
            if dialog.excluded[t]:
                continue
            before = posts[t]
            label = relabel.decide(before, before.act) if relabel else dialog.labels[t]
            if label is None:
                continue
            rows.append(before.features)
            labels.append(label)
            index.append(i)
    n_features = tracker.n_features
    X = np.vstack(rows) if rows else np.zeros((0, n_features))
    return TeacherDataset(
        X=X,
        y=np.asarray(labels, dtype=str),
        dialog_index=np.asarray(index, dtype=np.int64),
        skipped_dialogs=skipped,
    )
