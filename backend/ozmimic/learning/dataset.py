"""Labeled dialogs and the teacher dataset D = {(φ(b_{t-1}), label_t)} built from them."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field, replace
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
    `user_type` is only known in simulation. `shown[t]`, if given, is the φ(b_t) the
    wizard saw when deciding turn t+1 (stored with the turn; None where unknown).
    `posteriors`, if given, are b_0 … b_T as
    tracked while the dialog ran: `build_dataset` reuses them instead of filtering again
    when it works under the very θ (the same `DialogModel` object) they were computed
    under. They are a cache: not compared, not pickled.
    """

    acts: list[str]
    evidence: list[Evidence | None]
    labels: list[str | None]
    excluded: list[bool] = field(default_factory=list)
    user_type: str | None = None
    posteriors: list[Posterior] | None = field(default=None, compare=False, repr=False)
    # Arrays make == ambiguous; like the posteriors, a cache-like view, not compared.
    shown: list[NDArray[np.float64] | None] | None = field(default=None, repr=False, compare=False)

    def __post_init__(self) -> None:
        if not self.excluded:
            self.excluded = [False] * len(self.acts)
        if not len(self.acts) == len(self.evidence) == len(self.labels) == len(self.excluded):
            raise ValueError(
                f"dialog lengths differ: {len(self.acts)} acts, {len(self.evidence)} evidence, "
                f"{len(self.labels)} labels, {len(self.excluded)} excluded flags"
            )

        if self.shown is not None and len(self.shown) != len(self.acts):
            raise ValueError(f"{len(self.shown)} shown feature vectors for {len(self.acts)} acts")
        if self.posteriors is not None and len(self.posteriors) != len(self.acts) + 1:
            raise ValueError(
                f"{len(self.posteriors)} posteriors for {len(self.acts)} acts (need b_0 … b_T)"
            )

    def __len__(self) -> int:
        return len(self.acts)

    def __getstate__(self) -> dict[str, object]:
        # A posterior holds its tracker; sending it to another process would copy θ's
        # compiled matrices for a cache the receiver may not even use.
        return {**self.__dict__, "posteriors": None}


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
    kept = dialog.posteriors
    if kept is not None and kept[0].model is tracker.model:
        return kept
    return tracker.filter(list(dialog.acts), list(dialog.evidence))


def with_posteriors(
    tracker: BeliefTracker, dialogs: Sequence[LabeledDialog]
) -> list[LabeledDialog]:
    """The dialogs carrying b_0 … b_T under the tracker's θ, so that every later
    `build_dataset` under that same θ reuses them (a dialog impossible under θ is left
    as it is; `build_dataset` skips it)."""
    out = []
    for dialog in dialogs:
        try:
            posts = dialog_posteriors(tracker, dialog)
        except ImpossibleEvidenceError:
            posts = None
        out.append(replace(dialog, posteriors=posts))
    return out


def _shown_rows(dialog: LabeledDialog, n_features: int) -> list[NDArray[np.float64]] | None:
    """The φ the wizard saw at every labelled turn, or None if any is missing."""
    if dialog.shown is None:
        return None
    rows = []
    for t, label in enumerate(dialog.labels):
        if label is None or dialog.excluded[t]:
            continue
        phi = dialog.shown[t]
        if phi is None or len(phi) != n_features:
            return None
        rows.append(np.asarray(phi, dtype=np.float64))
    return rows


def build_dataset(
    tracker: BeliefTracker,
    dialogs: Sequence[LabeledDialog],
    relabel: Labeler | None = None,
    pairing: str = "rebuilt",
) -> TeacherDataset:
    """Pair each label with a φ: D = {(φ(b_{t-1}), label_t)}.

    ``pairing="rebuilt"`` filters every dialog with the tracker's θ and pairs the label
    with φ of the rebuilt belief. With `relabel`, labels are the teacher's decisions on
    those rebuilt beliefs: D is a set of pairs (b, π*(b)), so when b changes with θ the
    label must follow (only a scripted teacher can do that). ``pairing="shown"`` keeps a
    recorded label with the φ its wizard saw (`LabeledDialog.shown`), whatever θ is now;
    a dialog without them falls back to the rebuilt beliefs. A dialog whose evidence is
    impossible under θ (when it has to be filtered) is skipped and counted.
    """
    if pairing not in ("shown", "rebuilt"):
        raise ValueError(f"pairing must be 'shown' or 'rebuilt', not {pairing!r}")
    rows: list[np.ndarray] = []
    labels: list[str] = []
    index: list[int] = []
    skipped = 0
    for i, dialog in enumerate(dialogs):
        shown = (
            _shown_rows(dialog, tracker.n_features)
            if pairing == "shown" and relabel is None
            else None
        )
        if shown is not None:
            kept = [
                label
                for t, label in enumerate(dialog.labels)
                if label is not None and not dialog.excluded[t]
            ]
            rows.extend(shown)
            labels.extend(str(label) for label in kept)
            index.extend([i] * len(kept))
            continue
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
