"""The data window of a retrain: the last H dialogs as LabeledDialogs, and the held-out split.

Labels are the stored teacher labels (the wizard's decisions, corrected or added in review);
turns marked excluded stay in the dialog for EM but leave the classifier's data.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

from ozmimic.models import Dialog, Turn
from ozmimic.models_registry.service import evidence_dict


@dataclass
class Window:
    """Dialogs of the window (oldest first) with their database ids."""

    dialog_ids: list[int]
    dialogs: list[Any]  # ozmimic.learning.dataset.LabeledDialog

    def __len__(self) -> int:
        return len(self.dialogs)

    def split(self, holdout_every: int) -> tuple[Window, Window]:
        """(training, held-out): dialog ids divisible by ``holdout_every`` are held out.

        Splitting by id, not by position, keeps a dialog on the same side in every retrain,
        so the active policy was not trained on the held-out dialogs either.
        """
        train, held = Window([], []), Window([], [])
        for dialog_id, dialog in zip(self.dialog_ids, self.dialogs, strict=True):
            side = held if holdout_every > 1 and dialog_id % holdout_every == 0 else train
            side.dialog_ids.append(dialog_id)
            side.dialogs.append(dialog)
        return train, held

    def labeled_turns(self) -> int:
        return sum(
            1
            for dialog in self.dialogs
            for label, excluded in zip(dialog.labels, dialog.excluded, strict=True)
            if label is not None and not excluded
        )


def build_window(dialogs: Sequence[Dialog], turns: Sequence[Turn]) -> Window:
    """Observed turns of each dialog, in order; dialogs without one are left out."""
    from ozmimic.belief import Evidence
    from ozmimic.learning.dataset import LabeledDialog

    by_dialog: dict[int, list[Turn]] = {}
    for turn in turns:
        if turn.act is not None and turn.observation:
            by_dialog.setdefault(turn.dialog_id, []).append(turn)
    window = Window([], [])
    for dialog in dialogs:
        observed = sorted(by_dialog.get(dialog.id, []), key=lambda t: t.turn)
        if not observed:
            continue
        window.dialog_ids.append(dialog.id)
        window.dialogs.append(
            LabeledDialog(
                acts=[str(t.act) for t in observed],
                evidence=[Evidence.from_dict(evidence_dict(t.observation)) for t in observed],
                labels=[t.label for t in observed],
                excluded=[bool(t.excluded) for t in observed],
            )
        )
    return window
