"""Request and response bodies of the research workbench (/api/v1/review)."""

from __future__ import annotations

from datetime import datetime
from typing import Any, Literal

from pydantic import BaseModel, ConfigDict, Field

from ozmimic.dialogs.schemas import Marginals, Mode, Source, Suggestion

TAG_PATTERN = r"^[A-Za-z0-9_.:/ -]{1,64}$"


class DialogRow(BaseModel):
    """One line of the dialog browser."""

    id: int
    robot: str
    mode: Mode
    status: Literal["open", "ended"]
    turns: int
    model_version_id: int | None
    created_at: datetime
    ended_at: datetime | None
    excluded: bool
    user_type: str | None = Field(description="metadata.user_type, when the robot sent one")
    tags: list[str]
    unlabeled_turns: int = Field(description="Decided turns without a teacher label")


class DialogPage(BaseModel):
    items: list[DialogRow]
    next_cursor: int | None = Field(description="Pass as `cursor` for the next (older) page")


class ReplayTurn(BaseModel):
    """Turn t: a_t (decided from b_{t-1}), o_t, b_t, and how the act was chosen."""

    turn: int
    act: str | None
    summary_act: int | None
    speech_act: str | None
    source: Source | None
    decided_by: str | None
    mode: str | None = Field(default=None, description="The dialog's mode when decided")
    provenance: str | None = Field(
        default=None, description="wizard | accept | deadline | policy | coin"
    )
    decision_latency_ms: float | None
    suggestion: Suggestion | None
    confidence: float | None
    teacher_turn: bool | None
    label: str | None
    label_by: str | None
    label_at: datetime | None
    label_reason: str | None
    excluded: bool
    observation: dict[str, Any] | None
    belief: Marginals | None = Field(description="Marginals of b_t (null until observed)")
    model_version_id: int | None
    opened_at: datetime
    decided_at: datetime | None
    observed_at: datetime | None
    changes: int = Field(description="How many annotation events touch this turn")


class NoteOut(BaseModel):
    id: int
    turn: int | None
    body: str
    author: str
    created_at: datetime


class Replay(BaseModel):
    """A dialog turn by turn, with everything the reviewer annotates."""

    id: int
    robot: str
    mode: Mode
    beta: float
    exhibit: str | None
    metadata: dict[str, Any]
    status: Literal["open", "ended"]
    model_version_id: int | None
    created_by: str
    created_at: datetime
    ended_at: datetime | None
    end_reason: str | None
    excluded: bool
    initial_belief: Marginals = Field(description="b_0 under the dialog's model version")
    tags: list[str]
    notes: list[NoteOut]
    turns: list[ReplayTurn]


class AnnotationEventOut(BaseModel):
    id: int
    dialog_id: int
    turn: int | None
    field: str = Field(description="label | excluded | dialog_excluded | tag_added | tag_removed")
    old_value: Any
    new_value: Any
    old_by: str | None = Field(description="Who gave the replaced value")
    old_at: datetime | None
    actor: str
    at: datetime
    reason: str | None


class TurnLabelIn(BaseModel):
    model_config = ConfigDict(extra="forbid")
    label: str | None = Field(max_length=64, description="The teacher's act; null removes it")
    reason: str | None = Field(default=None, max_length=512)


class ExclusionIn(BaseModel):
    model_config = ConfigDict(extra="forbid")
    excluded: bool
    reason: str | None = Field(default=None, max_length=512)


class TagIn(BaseModel):
    model_config = ConfigDict(extra="forbid")
    tag: str = Field(pattern=TAG_PATTERN)


class NoteIn(BaseModel):
    model_config = ConfigDict(extra="forbid")
    body: str = Field(min_length=1, max_length=10_000)
    turn: int | None = Field(default=None, ge=1, le=100_000)


class TagCount(BaseModel):
    tag: str
    dialogs: int


class ReviewerCount(BaseModel):
    reviewer: str
    label_changes: int


class Agreement(BaseModel):
    """Cohen's kappa of two reviewers' labels on the turns both labeled."""

    reviewer_a: str
    reviewer_b: str
    n_turns: int
    observed_agreement: float | None
    kappa: float | None = Field(description="null when fewer than 2 common turns or one class")
    labels: list[str]
    confusion_matrix: list[list[int]] = Field(description="rows: reviewer_a, columns: reviewer_b")


class CounterfactualTurn(BaseModel):
    turn: int
    recorded_act: str | None
    recorded_suggestion: str | None
    action: str | None = Field(description="What the chosen source would have done")
    confidence: float | None
    ranking: list[dict[str, Any]]
    belief: Marginals = Field(description="b_{t-1} re-filtered under the chosen θ")


class Counterfactual(BaseModel):
    dialog_id: int
    source: str = Field(description="model:<id> or teacher:<name>")
    model_version_id: int
    turns: list[CounterfactualTurn]


class ActMetrics(BaseModel):
    precision: float
    recall: float
    support: int


class ReliabilityBin(BaseModel):
    low: float
    high: float
    turns: int
    confidence: float = Field(description="mean confidence of the top suggestion in the bin")
    accuracy: float = Field(description="how often the wizard chose that suggestion")


class Calibration(BaseModel):
    """How far the suggestions' confidence is from how often they are right."""

    ece: float = Field(description="expected calibration error (turn-weighted |acc − conf|)")
    turns: int
    bins: list[ReliabilityBin]


class VersionMetrics(BaseModel):
    """Table 3 for one version: its policy on the labeled turns of the chosen dialogs it
    was not trained on (teaching dialogs left out too), θ re-filtered."""

    model_version_id: int
    n_dialogs: int
    n_turns: int
    labels: list[str]
    per_act: dict[str, ActMetrics]
    confusion_matrix: list[list[int]] = Field(description="rows: teacher label, cols: policy")
    accuracy: float | None
    macro_f1: float | None
    stored: dict[str, Any] = Field(description="The metrics saved when the version was trained")
    evaluated_on: str = Field(description="Which dialogs were scored, in words")
    dialog_ids: list[int] = Field(description="The dialogs scored (with a reported turn)")
    left_out_trained: int = Field(
        description="Chosen dialogs left out: the version trained on them"
    )
    left_out_teaching: int = Field(description="Chosen dialogs left out: teaching dialogs")
    calibration: Calibration | None = Field(description="Reliability curve and ECE")


class VersionComparison(BaseModel):
    """Two versions' Table 3 on the same dialogs: the chosen ones NEITHER version was
    trained on (teaching dialogs left out), each policy on beliefs under its own θ."""

    a: VersionMetrics
    b: VersionMetrics
    dialog_ids: list[int] = Field(description="The dialogs both tables scored")
    evaluated_on: str = Field(description="Which dialogs were scored, in words")


class ParameterSeries(BaseModel):
    name: str = Field(description="e.g. P(g_more=true | a=present, g_more_prev=true)")
    variable: str
    values: list[float | None]


class ParameterHistory(BaseModel):
    """Fig. 4: learned θ entries over the versions."""

    versions: list[int]
    created_at: list[datetime]
    series: list[ParameterSeries]


class SubsetAccuracy(BaseModel):
    subset: str
    n_dialogs: int
    accuracy: list[float | None]


class AccuracyHistory(BaseModel):
    """Fig. 5: each version's accuracy on ground-truth subsets (dialogs tagged so)."""

    versions: list[int]
    subsets: list[SubsetAccuracy]


class InterventionPoint(BaseModel):
    first_dialog_id: int
    last_dialog_id: int
    started_at: datetime
    suggested_turns: int
    overrides: int
    rate: float | None


class InterventionHistory(BaseModel):
    """Overrides per suggested turn over time, in blocks of `bucket` dialogs."""

    bucket: int
    points: list[InterventionPoint]


class ImportResult(BaseModel):
    dialogs: int
    turns: int
    dialog_ids: list[int]
    skipped: list[str] = Field(description="Why an input dialog was not imported")
