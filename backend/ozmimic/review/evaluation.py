"""Counterfactual suggestions and the lifetime dashboard's figures (Table 3, Fig. 4, Fig. 5).

The numbers come from the learning package (`classification_metrics`, `build_dataset`,
`policy_accuracy`) so the workbench and the retrain job measure a policy the same way.
Every figure re-filters the recorded acts and observations with the θ of the version
being judged: a version's policy is only meaningful on beliefs built with its own model.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

from sqlalchemy.orm import Session

from ozmimic.db.base import aware
from ozmimic.dialogs.codec import evidence_of
from ozmimic.errors import Conflict, InvalidInput, NotFound
from ozmimic.orm import Dialog, ModelVersion, Turn
from ozmimic.registry.cache import LoadedModel, build_loaded_model
from ozmimic.registry.repository import ModelVersionRepository
from ozmimic.retraining.window import is_reported, is_teaching_dialog, labeled_dialogs
from ozmimic.review.repository import DialogFilter, ReviewRepository
from ozmimic.review.runtime import ReviewRuntime
from ozmimic.review.schemas import (
    AccuracyHistory,
    ActMetrics,
    Calibration,
    Counterfactual,
    CounterfactualTurn,
    InterventionHistory,
    InterventionPoint,
    ParameterHistory,
    ParameterSeries,
    SubsetAccuracy,
    VersionComparison,
    VersionMetrics,
)

# Evaluations read at most this many dialogs (the newest), so a page never takes minutes.
MAX_EVALUATION_DIALOGS = 2000


def trained_on(row: ModelVersion) -> set[int]:
    """The dialogs a version's policy was trained on (all of its window for versions
    stored before the split was recorded; none for a hand-crafted or imported one)."""
    metrics = row.metrics or {}
    if "train_dialog_ids" in metrics:
        return {int(i) for i in metrics["train_dialog_ids"]}
    return {int(i) for i in row.data_window or []}


@dataclass(frozen=True)
class _Unseen:
    """The dialogs a Table 3 scores (`data`, ids `scored`) and how many were left out."""

    data: list[Any]
    scored: list[int]
    trained: int  # left out: a version being scored was trained on them
    trained_by: dict[int, int]  # of the chosen dialogs, how many each version trained on
    teaching: int


def observed_prefix(turns: Sequence[Turn]) -> list[Turn]:
    """Turns 1..k that have an act and an observation (what the filter can replay)."""
    result = []
    for turn in turns:
        if turn.act is None or turn.observation is None:
            break
        result.append(turn)
    return result


class Evaluator:
    """Figures for the dashboard and the replay's counterfactual column."""

    def __init__(self, session: Session, runtime: ReviewRuntime) -> None:
        self.session = session
        self.runtime = runtime
        self.repo = ReviewRepository(session)
        self.versions = ModelVersionRepository(session)

    def _version(self, version_id: int | None) -> LoadedModel:
        if version_id is None:
            return self.runtime.models.get(self.session)
        if self.versions.get(version_id) is None:
            raise NotFound(f"no model version {version_id}", field="version")
        return self.runtime.models.version(self.session, version_id)

    # ---- counterfactual -------------------------------------------------------------------
    def counterfactual(
        self, dialog_id: int, version_id: int | None, teacher: str | None
    ) -> Counterfactual:
        """What version `version_id`'s policy (or a scripted teacher) would have suggested
        at each turn, on b_{t-1} re-filtered with that version's θ."""
        from ozmimic.belief import ImpossibleEvidenceError
        from ozmimic.policy import get_teacher

        dialog = self.repo.dialog(dialog_id)
        if dialog is None:
            raise NotFound(f"no dialog with id {dialog_id}", field="dialog_id")
        loaded = self._version(version_id)
        scripted = None
        if teacher is not None:
            try:
                scripted = get_teacher(teacher, self.runtime.domain)
            except ValueError as error:
                raise InvalidInput(str(error), field="teacher") from error
        elif loaded.policy is None:
            raise Conflict(
                f"model version {loaded.version_id} has no trained policy; choose another "
                "version or a scripted teacher",
                field="version",
            )
        turns = self.repo.turns(dialog.id)
        observed = observed_prefix(turns)
        evidence = [evidence_of(t.observation) for t in observed]
        try:
            posteriors = loaded.tracker.filter([str(t.act) for t in observed], evidence)
        except ImpossibleEvidenceError as error:
            raise Conflict(
                f"the dialog's observations are impossible under version "
                f"{loaded.version_id}: {error}",
                field="version",
            ) from error
        result = []
        for turn, before in zip(turns, posteriors, strict=False):
            if scripted is not None:
                action: str | None = scripted.decide(before, before.act)
                confidence, ranking = None, []
            else:
                ranked = loaded.policy.rank(before.features, k=3)  # type: ignore[union-attr]
                action, confidence = ranked[0]
                ranking = [{"action": a, "p": p} for a, p in ranked]
            recorded = turn.suggestion.get("action") if turn.suggestion else None
            result.append(
                CounterfactualTurn(
                    turn=turn.turn,
                    recorded_act=turn.act,
                    recorded_suggestion=recorded,
                    action=action,
                    confidence=confidence,
                    ranking=ranking,
                    belief=before.marginals,
                )
            )
        source = f"teacher:{teacher}" if teacher is not None else f"model:{loaded.version_id}"
        return Counterfactual(
            dialog_id=dialog.id, source=source, model_version_id=loaded.version_id, turns=result
        )

    # ---- Table 3 -----------------------------------------------------------------------------
    def _labeled(self, f: DialogFilter, limit: int) -> tuple[list[Dialog], list[Any]]:
        ids = self.repo.dialog_ids(f, limit)
        dialogs = self.repo.dialogs(ids)
        return dialogs, labeled_dialogs(dialogs, self.repo.turns_of(ids))

    def version_metrics(
        self, version_id: int, f: DialogFilter, limit: int = MAX_EVALUATION_DIALOGS
    ) -> VersionMetrics:
        """Table 3 of one version on the chosen dialogs it was not trained on."""
        row, loaded = self._trained_version(version_id, "version_id")
        split = self._unseen(f, limit, {version_id: trained_on(row)})
        evaluated_on = (
            f"{len(split.scored)} dialogs version {version_id} was not trained on (held out "
            f"from its retrain, or ended after it); left out: {split.trained} it was trained "
            f"on, {split.teaching} teaching dialogs"
        )
        return self._table3(row, loaded, split, evaluated_on)

    def compare(
        self, a: int, b: int, f: DialogFilter, limit: int = MAX_EVALUATION_DIALOGS
    ) -> VersionComparison:
        """Table 3 of two versions on the same dialogs: those NEITHER was trained on."""
        row_a, loaded_a = self._trained_version(a, "a")
        row_b, loaded_b = self._trained_version(b, "b")
        split = self._unseen(f, limit, {a: trained_on(row_a), b: trained_on(row_b)})
        by = ", ".join(f"{n} by version {v}" for v, n in split.trained_by.items())
        evaluated_on = (
            f"{len(split.scored)} dialogs neither version {a} nor version {b} was trained on "
            f"(held out from both retrains, or ended after both); left out: {split.trained} "
            f"one of them was trained on ({by}), {split.teaching} teaching dialogs"
        )
        return VersionComparison(
            a=self._table3(row_a, loaded_a, split, evaluated_on),
            b=self._table3(row_b, loaded_b, split, evaluated_on),
            dialog_ids=split.scored,
            evaluated_on=evaluated_on,
        )

    def _trained_version(self, version_id: int, field: str) -> tuple[ModelVersion, LoadedModel]:
        row = self.versions.get(version_id)
        if row is None:
            raise NotFound(f"no model version {version_id}", field=field)
        loaded = self._version(version_id)
        if loaded.policy is None:
            raise Conflict(f"model version {version_id} has no trained policy", field=field)
        return row, loaded

    def _unseen(self, f: DialogFilter, limit: int, trained: dict[int, set[int]]) -> _Unseen:
        """The chosen dialogs none of the versions was trained on, teaching dialogs left
        out (their visitors are θ's own samples, not people)."""
        candidates = self.repo.dialogs(self.repo.dialog_ids(f, limit))
        seen = set().union(*trained.values())
        teaching = [d for d in candidates if d.id not in seen and is_teaching_dialog(d)]
        chosen = [d for d in candidates if d.id not in seen and not is_teaching_dialog(d)]
        turns = self.repo.turns_of([d.id for d in chosen])
        reported = {t.dialog_id for t in turns if is_reported(t)}
        return _Unseen(
            data=labeled_dialogs(chosen, turns),
            scored=[d.id for d in chosen if d.id in reported],
            trained=sum(1 for d in candidates if d.id in seen),
            trained_by={v: sum(1 for d in candidates if d.id in ids) for v, ids in trained.items()},
            teaching=len(teaching),
        )

    def _table3(
        self, row: ModelVersion, loaded: LoadedModel, split: _Unseen, evaluated_on: str
    ) -> VersionMetrics:
        """One version's policy on `split`'s dialogs, re-filtered under its own θ."""
        from ozmimic.learning.dataset import build_dataset
        from ozmimic.learning.evaluation import reliability
        from ozmimic.learning.retrain import classification_metrics

        assert loaded.policy is not None
        dataset = build_dataset(loaded.tracker, split.data)
        if len(dataset) == 0:
            raise Conflict(
                f"no labeled turn to evaluate version {row.id} on: the chosen dialogs are "
                f"all ones it (or the version it is compared with) was trained on "
                f"({split.trained}) or teaching dialogs ({split.teaching})"
            )
        predicted = loaded.policy.predict(dataset.X)
        present = {str(v) for v in dataset.y} | {str(v) for v in predicted}
        labels = [a for a in self.runtime.domain.system_act_names if a in present]
        labels += sorted(present - set(labels))
        metrics = classification_metrics(dataset.y, predicted, labels)
        calibration = reliability(loaded.policy, dataset.X, dataset.y)
        return VersionMetrics(
            model_version_id=row.id,
            n_dialogs=len(split.data),
            n_turns=len(dataset),
            labels=labels,
            per_act={a: ActMetrics(**m) for a, m in metrics["per_act"].items()},
            confusion_matrix=metrics["confusion_matrix"],
            accuracy=metrics["accuracy"],
            macro_f1=metrics["macro_f1"],
            stored=row.metrics or {},
            evaluated_on=evaluated_on,
            dialog_ids=split.scored,
            left_out_trained=split.trained,
            left_out_teaching=split.teaching,
            calibration=None if calibration is None else Calibration(**calibration),
        )

    # ---- Fig. 4 --------------------------------------------------------------------------------
    def parameter_history(self, variables: Sequence[str] | None) -> ParameterHistory:
        from ozmimic.belief import DialogModel

        rows = [v for v in self.versions.list() if v.domain == self.runtime.domain.name]
        series: dict[str, ParameterSeries] = {}
        for position, row in enumerate(rows):
            model = DialogModel.from_dict(row.theta, self.runtime.domain)
            for name, variable, value in _learnable_entries(model, variables):
                entry = series.setdefault(
                    name,
                    ParameterSeries(name=name, variable=variable, values=[None] * len(rows)),
                )
                entry.values[position] = value
        return ParameterHistory(
            versions=[r.id for r in rows],
            created_at=[aware(r.created_at) for r in rows],
            series=list(series.values()),
        )

    # ---- Fig. 5 --------------------------------------------------------------------------------
    def accuracy_history(
        self, subsets: Sequence[str], version_ids: Sequence[int] | None
    ) -> AccuracyHistory:
        from ozmimic.learning.retrain import policy_accuracy

        rows = self._policy_versions(version_ids)
        loaded = [build_loaded_model(r, self.runtime.domain) for r in rows]
        result = []
        for subset in subsets:
            _, data = self._labeled(DialogFilter(tag=subset), MAX_EVALUATION_DIALOGS)
            accuracies: list[float | None] = []
            for model in loaded:
                value = (
                    policy_accuracy(model.policy, model.tracker, data)
                    if data and model.policy is not None
                    else None
                )
                accuracies.append(None if value is None or value != value else float(value))
            result.append(SubsetAccuracy(subset=subset, n_dialogs=len(data), accuracy=accuracies))
        return AccuracyHistory(versions=[r.id for r in rows], subsets=result)

    def _policy_versions(self, version_ids: Sequence[int] | None) -> list[ModelVersion]:
        rows = [v for v in self.versions.list() if v.policy is not None]
        if version_ids:
            wanted = set(version_ids)
            rows = [v for v in rows if v.id in wanted]
        return rows

    # ---- interventions -----------------------------------------------------------------------
    def interventions(self, bucket: int, last: int) -> InterventionHistory:
        counts = self.repo.intervention_counts(last)
        points = []
        for start in range(0, len(counts), bucket):
            block = counts[start : start + bucket]
            suggested = sum(c[2] for c in block)
            overrides = sum(c[3] for c in block)
            points.append(
                InterventionPoint(
                    first_dialog_id=block[0][0],
                    last_dialog_id=block[-1][0],
                    started_at=aware(block[0][1]),
                    suggested_turns=suggested,
                    overrides=overrides,
                    rate=overrides / suggested if suggested else None,
                )
            )
        return InterventionHistory(bucket=bucket, points=points)


def _learnable_entries(model: Any, variables: Sequence[str] | None) -> list[tuple[str, str, float]]:
    """Every learnable CPD entry as (readable name, variable, probability)."""
    entries = []
    for cpd in model.tabular_cpds():
        variable = cpd["variable"]
        if not cpd["learnable"] or (variables and variable not in variables):
            continue
        parents: list[str] = cpd["parents"]
        names = cpd["state_names"]
        columns = _parent_configurations(parents, names)
        for i, state in enumerate(names[variable]):
            for j, config in enumerate(columns):
                given = ", ".join(f"{p}={s}" for p, s in config)
                label = f"P({variable}={state} | {given})" if given else f"P({variable}={state})"
                entries.append((label, variable, float(cpd["values"][i][j])))
    return entries


def _parent_configurations(
    parents: Sequence[str], names: dict[str, list[str]]
) -> list[list[tuple[str, str]]]:
    """Parent value combinations in pgmpy column order (the last parent varies fastest)."""
    configurations: list[list[tuple[str, str]]] = [[]]
    for parent in parents:
        configurations = [[*c, (parent, s)] for c in configurations for s in names[parent]]
    return configurations
