"""The data window of a retrain: the last H dialogs as LabeledDialogs, and its splits.

Labels are the stored teacher labels (the wizard's decisions, corrected or added in review),
each with the φ its wizard saw; turns marked excluded stay in the dialog for EM but leave
the classifier's data. Teaching dialogs (visitor sampled from θ) train the classifier only.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

from ozmimic.dialogs.codec import evidence_of
from ozmimic.orm import Dialog, Turn


def is_teaching_dialog(dialog: Dialog) -> bool:
    """A dialog whose visitor was sampled from θ (the console's teaching mode, paper
    section 4 step 3): its labels teach the classifier, but its observations are θ's
    own, so it neither informs EM nor measures how well a policy does with people."""
    meta = dialog.meta or {}
    return bool(meta.get("teaching")) or meta.get("user_type") == "model"


def labeled_dialog(turns: Sequence[Turn]) -> Any:
    """One dialog's reported turns, in order, as a LabeledDialog.

    A turn counts once its act is decided and its observation reported, even an empty
    one (nothing heard, nothing seen: still a turn of the dialog, so the acts after it
    keep their places). Each turn carries the φ its wizard saw (``Turn.features``).
    """
    import numpy as np

    from ozmimic.learning.dataset import LabeledDialog

    observed = [t for t in sorted(turns, key=lambda t: t.turn) if is_reported(t)]
    return LabeledDialog(
        acts=[str(t.act) for t in observed],
        evidence=[evidence_of(t.observation) for t in observed],
        labels=[t.label for t in observed],
        excluded=[bool(t.excluded) for t in observed],
        shown=[
            None if t.features is None else np.asarray(t.features, dtype=np.float64)
            for t in observed
        ],
    )


def is_reported(turn: Turn) -> bool:
    """The turn's act is decided and its observation reported (``{}`` when empty)."""
    return turn.act is not None and turn.observation is not None


def labeled_dialogs(dialogs: Sequence[Dialog], turns: Sequence[Turn]) -> list[Any]:
    """Recorded dialogs as the learning package's LabeledDialog (reported turns only);
    dialogs with no reported turn are left out."""
    by_dialog: dict[int, list[Turn]] = {}
    for turn in turns:
        if is_reported(turn):
            by_dialog.setdefault(turn.dialog_id, []).append(turn)
    return [labeled_dialog(by_dialog[d.id]) for d in dialogs if d.id in by_dialog]


@dataclass
class Window:
    """Dialogs of the window (oldest first) with their database ids."""

    dialog_ids: list[int]
    dialogs: list[Any]  # ozmimic.learning.dataset.LabeledDialog
    teaching: list[bool] = field(default_factory=list)

    def __post_init__(self) -> None:
        if not self.teaching:
            self.teaching = [False] * len(self.dialogs)

    def __len__(self) -> int:
        return len(self.dialogs)

    def _pick(self, keep: Sequence[bool]) -> Window:
        rows = [i for i, k in enumerate(keep) if k]
        return Window(
            [self.dialog_ids[i] for i in rows],
            [self.dialogs[i] for i in rows],
            [self.teaching[i] for i in rows],
        )

    def split(self, holdout_every: int) -> tuple[Window, Window]:
        """(training, held-out): dialog ids divisible by ``holdout_every`` are held out,
        and so is no teaching dialog (it measures θ's own visitor, not a person).

        Splitting by id, not by position, keeps a dialog on the same side in every retrain,
        so the active policy was not trained on the held-out dialogs either.
        """
        held = [
            holdout_every > 1 and dialog_id % holdout_every == 0 and not teaching
            for dialog_id, teaching in zip(self.dialog_ids, self.teaching, strict=True)
        ]
        return self._pick([not h for h in held]), self._pick(held)

    def people(self) -> Window:
        """The dialogs with a real visitor: what EM learns θ from."""
        return self._pick([not t for t in self.teaching])

    def labeled_turns(self) -> int:
        return sum(
            1
            for dialog in self.dialogs
            for label, excluded in zip(dialog.labels, dialog.excluded, strict=True)
            if label is not None and not excluded
        )


def build_window(dialogs: Sequence[Dialog], turns: Sequence[Turn]) -> Window:
    """Reported turns of each dialog, in order; dialogs without one are left out."""
    reported = {t.dialog_id for t in turns if t.act is not None and t.observation is not None}
    kept = [d for d in dialogs if d.id in reported]
    return Window(
        [d.id for d in kept],
        labeled_dialogs(kept, turns),
        [is_teaching_dialog(d) for d in kept],
    )
