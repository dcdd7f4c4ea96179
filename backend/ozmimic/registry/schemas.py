"""Request and response bodies of the model registry."""

from __future__ import annotations

from datetime import datetime
from typing import Any

from pydantic import BaseModel, ConfigDict, Field


class ModelVersionInfo(BaseModel):
    id: int
    domain: str
    source: str = Field(description="handcrafted | retrain | import")
    parent_id: int | None
    active: bool
    has_policy: bool
    n_dialogs: int
    metrics: dict[str, Any]
    note: str | None
    created_by: str
    created_at: datetime
    trigger: str | None = Field(
        default=None, description="What started the retrain: dialogs:E, interval:N, api:…, cli"
    )
    data_window: list[int] | None = Field(
        default=None, description="Ids of the ended dialogs it was learned from, oldest first"
    )
    timings: dict[str, float] | None = Field(default=None, description="Seconds per stage")
    gate: dict[str, Any] | None = Field(
        default=None,
        description="Held-out teacher-data gate: decision, reason, candidate/active accuracy",
    )
    iteration: int | None = Field(default=None, description="Retrain iteration i")
    dagger_beta: float | None = Field(
        default=None, description="β of dagger dialogs opened without one under this version"
    )


class TabularCpdInfo(BaseModel):
    """One CPD in pgmpy TabularCPD layout (values[i][j] = P(state i | parent column j))."""

    variable: str
    variable_card: int
    parents: list[str]
    evidence_card: list[int]
    state_names: dict[str, list[str]]
    values: list[list[float]]
    learnable: bool


class PolicySummary(BaseModel):
    estimator: str | None
    classes: list[str]
    n_features: int | None
    cv_scores: dict[str, float]


class ActiveModelInfo(BaseModel):
    version: ModelVersionInfo
    cpds: list[TabularCpdInfo]
    policy: PolicySummary | None


class ModelExport(BaseModel):
    """Everything needed to rebuild the version elsewhere (θ and policy as stored)."""

    version: ModelVersionInfo
    theta: dict[str, Any]
    policy: dict[str, Any] | None


class RetrainRequest(BaseModel):
    model_config = ConfigDict(extra="forbid")
    horizon: int | None = Field(default=None, ge=1, le=100_000, description="Last H dialogs")
    activate: bool = True
    learn_model: bool = Field(default=True, description="EM on θ (False keeps the active θ)")


class RetrainResponse(BaseModel):
    version: ModelVersionInfo
    activated: bool
    seconds: float
    reason: str = Field(default="", description="Why it was (not) activated")
