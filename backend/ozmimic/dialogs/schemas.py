"""Request and response bodies of the robot/wizard turn loop (the robot contract v1)."""

from __future__ import annotations

from datetime import datetime
from typing import Any, Literal

from pydantic import BaseModel, ConfigDict, Field, field_validator

Mode = Literal["wizard", "dagger", "autonomous", "supervised"]
Source = Literal["wizard", "policy"]
# Who decided a turn's act; only "wizard" and "accept" are teacher labels.
ProvenanceName = Literal["wizard", "accept", "deadline", "policy", "coin"]
WaitingFor = Literal["deadline", "confirmation", "wizard"]
ROBOT_PATTERN = r"^[A-Za-z0-9_.:-]{1,128}$"
ACT_NAME = Field(min_length=1, max_length=64)
PROBABILITY_TOLERANCE = 1e-3

Marginals = dict[str, dict[str, float]]


class RankedAct(BaseModel):
    action: str
    p: float


class Suggestion(BaseModel):
    """The learned policy's proposal for the current turn, from φ(b_{t-1})."""

    action: str
    confidence: float
    ranking: list[RankedAct]


class DialogCreate(BaseModel):
    model_config = ConfigDict(extra="forbid")
    robot: str = Field(pattern=ROBOT_PATTERN, description="The robot's name")
    mode: Mode = "wizard"
    beta: float | None = Field(
        default=None,
        ge=0.0,
        le=1.0,
        description="dagger: probability that the wizard's act runs (default 0.5)",
    )
    exhibit: str | None = Field(default=None, max_length=256)
    metadata: dict[str, Any] = Field(default_factory=dict, max_length=64)
    seed: int | None = Field(
        default=None, ge=0, lt=2**31, description="Seed of the dagger β coins (default random)"
    )


class DialogUpdate(BaseModel):
    """Switch a dialog's mode or β; applies from the next turn that becomes current."""

    model_config = ConfigDict(extra="forbid")
    mode: Mode | None = None
    beta: float | None = Field(default=None, ge=0.0, le=1.0)


class Pending(BaseModel):
    """supervised: what the current, undecided turn waits for."""

    turn: int
    action: str | None = Field(description="The proposed act (null: no policy yet)")
    confidence: float | None
    deadline: datetime | None = Field(
        description="When the proposal commits unless a wizard decides or holds first "
        "(null: it waits for a confirmation or for the wizard)"
    )
    held: bool
    waiting_for: WaitingFor


class DialogOut(BaseModel):
    id: int
    robot: str
    mode: Mode
    beta: float
    exhibit: str | None
    metadata: dict[str, Any]
    status: Literal["open", "ended"]
    turn: int = Field(description="The current turn (the last one once ended)")
    belief: Marginals = Field(description="Marginals of b_{turn-1}")
    suggestion: Suggestion | None
    model_version_id: int | None
    created_by: str
    created_at: datetime
    ended_at: datetime | None
    end_reason: str | None
    pending: Pending | None = Field(
        default=None, description="supervised: the current turn's proposal (not in lists)"
    )
    last_activity_at: datetime | None = Field(
        default=None, description="The robot's last request on this dialog (or its opening)"
    )
    stale: bool = Field(
        default=False,
        description="Open, and its robot silent for longer than OZMIMIC_STALE_AFTER_SECONDS",
    )


class NextAction(BaseModel):
    turn: int
    action: str
    summary_act: int
    speech_act: str | None
    source: Source
    confidence: float | None


class UserActProbability(BaseModel):
    model_config = ConfigDict(extra="forbid")
    act: str = ACT_NAME
    p: float = Field(ge=0.0, le=1.0)


def _check_distribution(values: list[float], field: str) -> None:
    total = sum(values)
    if abs(total - 1.0) > PROBABILITY_TOLERANCE:
        raise ValueError(f"{field} probabilities sum to {total:.4g}, not 1")


class ObservationIn(BaseModel):
    """What the robot perceived after executing turn t's act (o_t)."""

    model_config = ConfigDict(extra="forbid")
    turn: int = Field(ge=1, le=100_000)
    user_act: str | list[UserActProbability] | None = Field(
        default=None, description="A user act, or an n-best list [{act, p}] summing to 1"
    )
    attention: bool | float | None = Field(
        default=None, description="o_att: true/false or P(attention) in [0, 1]"
    )
    o_more: str | dict[str, float] | None = None
    o_quest: str | dict[str, float] | None = None
    transcript: str | None = Field(
        default=None,
        max_length=1000,
        description="What the recogniser heard, as text: shown and exported, never evidence",
    )

    @field_validator("user_act")
    @classmethod
    def _user_act_sums_to_one(
        cls, value: str | list[UserActProbability] | None
    ) -> str | list[UserActProbability] | None:
        if isinstance(value, list):
            if not value or len(value) > 64:
                raise ValueError("give between 1 and 64 user act hypotheses")
            names = [item.act for item in value]
            if len(set(names)) != len(names):
                raise ValueError("a user act appears twice")
            _check_distribution([item.p for item in value], "user_act")
        return value

    @field_validator("attention")
    @classmethod
    def _attention_is_probability(cls, value: bool | float | None) -> bool | float | None:
        if isinstance(value, float) and not 0.0 <= value <= 1.0:
            raise ValueError("attention must be a boolean or a probability in [0, 1]")
        return value

    @field_validator("o_more", "o_quest")
    @classmethod
    def _distribution_sums_to_one(
        cls, value: str | dict[str, float] | None
    ) -> str | dict[str, float] | None:
        if isinstance(value, dict):
            if not value or len(value) > 64:
                raise ValueError("give between 1 and 64 values")
            if any(not 0.0 <= p <= 1.0 for p in value.values()):
                raise ValueError("probabilities must lie in [0, 1]")
            _check_distribution(list(value.values()), "observation")
        return value


class ObservationResult(BaseModel):
    turn: int
    belief: Marginals = Field(description="Marginals of b_turn")
    suggestion: Suggestion | None = Field(description="For the next turn (null once done)")
    done: bool
    next_turn: int | None
    pending: Pending | None = Field(
        default=None,
        description="supervised: the next turn's proposal and its deadline, as "
        "GET /api/v1/dialogs/{id} shows it (null in other modes and once done)",
    )


class DecisionIn(BaseModel):
    """The wizard's (teacher's) choice for the current turn."""

    model_config = ConfigDict(extra="forbid")
    turn: int = Field(ge=1, le=100_000)
    action: str = ACT_NAME
    speech_act: str | None = Field(default=None, max_length=512)
    accept: bool = Field(
        default=False, description="The wizard accepted the shown suggestion (provenance accept)"
    )
    provenance: Literal["wizard", "accept"] | None = Field(
        default=None, description='Same as accept: true when "accept"'
    )
    reason: str | None = Field(
        default=None, max_length=512, description="Why, when the act overrides the suggestion"
    )


class HoldIn(BaseModel):
    """Stop the clock of the current turn's proposal until a wizard decides."""

    model_config = ConfigDict(extra="forbid")
    turn: int = Field(ge=1, le=100_000)


class DecisionResult(BaseModel):
    turn: int
    action: str = Field(description="The act that runs this turn")
    executed: bool = Field(description="False when the policy's act ran and this is a label")
    source: Source
    label: str


class LabelIn(BaseModel):
    model_config = ConfigDict(extra="forbid")
    label: str | None = Field(default=None, max_length=64, description="null removes it")
    reason: str | None = Field(default=None, max_length=512)
    excluded: bool | None = Field(default=None, description="Leave this turn out of training")


class DialogEndIn(BaseModel):
    model_config = ConfigDict(extra="forbid")
    reason: str | None = Field(default=None, max_length=128)


class TurnOut(BaseModel):
    model_config = ConfigDict(from_attributes=True)
    turn: int
    act: str | None
    summary_act: int | None
    speech_act: str | None
    source: Source | None
    confidence: float | None
    decided_by: str | None
    mode: Mode | None = Field(default=None, description="The dialog's mode when decided")
    provenance: ProvenanceName | None = Field(default=None, description="Who decided the act")
    proposal_deadline: datetime | None = None
    held: bool = False
    suggestion: Suggestion | None
    teacher_turn: bool | None
    beta_coin: float | None
    label: str | None
    label_by: str | None
    label_at: datetime | None
    label_reason: str | None
    excluded: bool
    observation: dict[str, Any] | None
    belief: Marginals | None = Field(default=None, description="Marginals of b_turn once observed")
    model_version_id: int | None
    opened_at: datetime
    decided_at: datetime | None
    observed_at: datetime | None
    decision_latency_ms: float | None


class DialogDetail(DialogOut):
    turns: list[TurnOut]


class UnlabeledTurn(BaseModel):
    """A turn the policy decided (dagger β coin, autonomous) that nobody has labelled yet."""

    dialog_id: int
    robot: str
    dialog_status: Literal["open", "ended"]
    turn: int
    act: str
    speech_act: str | None
    confidence: float | None
    decided_by: str | None
    decided_at: datetime | None
    suggestion: Suggestion | None
    belief: Marginals | None = Field(
        description="Marginals of b_{turn-1}, the belief the policy decided from (null: b_0)"
    )
