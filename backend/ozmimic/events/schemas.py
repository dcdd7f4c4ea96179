"""The live events of ``GET /api/v1/events``: one model per event type, and their union.

Each SSE message's ``data`` is one `LiveEventOut` as JSON; ``type`` tells which. The
models document the stream (they are components of /openapi.json, so the console's types
are generated from them like the REST ones); the publishers are the turn engine's effects
(`ozmimic.dialogs.engine`), the review service's label edits and the model registry.
"""

from __future__ import annotations

from typing import Annotated, Any, Literal

from pydantic import BaseModel, ConfigDict, Field, RootModel

from ozmimic.dialogs.schemas import DialogOut, Marginals, Source, Suggestion

__all__ = [
    "DecisionEvent",
    "DialogEndedEvent",
    "DialogOpenedEvent",
    "DialogStaleEvent",
    "LabelEvent",
    "LiveEventOut",
    "ModeEvent",
    "ModelActivatedEvent",
    "ObservationEvent",
    "ProposalEvent",
    "SuggestionEvent",
    "TruncatedPayload",
]


class _Payload(BaseModel):
    model_config = ConfigDict(extra="forbid")


class TruncatedPayload(_Payload):
    """What is left of a payload too large for PostgreSQL's NOTIFY, when the event was
    published by another replica: reload what the event names."""

    truncated: Literal[True]


class _Envelope(BaseModel):
    model_config = ConfigDict(extra="forbid")
    id: str = Field(description="`<boot>-<sequence>`; resume after it with Last-Event-ID")
    dialog_id: int | None = Field(description="The dialog it is about (null: none)")
    turn: int | None = Field(description="The turn it is about (null: none)")
    robot: str | None = Field(description="The dialog's robot (null: none)")
    at: float = Field(description="When it was published (Unix time, seconds)")


class DialogOpenedPayload(_Payload):
    dialog: DialogOut = Field(description="The answer of POST /api/v1/dialogs")


class DialogOpenedEvent(_Envelope):
    """A dialog was opened; its first turn is current."""

    type: Literal["dialog.opened"]
    payload: DialogOpenedPayload | TruncatedPayload


class SuggestionPayload(_Payload):
    suggestion: Suggestion | None = Field(description="The policy's proposal (null: no policy)")
    teacher_turn: bool = Field(description="The wizard's act runs this turn (else the policy's)")
    decided: bool = Field(description="The policy's act was executed at once")


class SuggestionEvent(_Envelope):
    """``turn`` became current, with the policy's suggestion for it."""

    type: Literal["suggestion"]
    payload: SuggestionPayload | TruncatedPayload


class DecisionPayload(_Payload):
    action: str = Field(description="The act that runs this turn")
    summary_act: int
    speech_act: str | None
    source: Source
    confidence: float | None = Field(description="The policy's, when it decided")
    executed: bool = Field(description="False when the policy's act runs and this is a label")
    label: str | None = Field(description="The teacher's label of the turn")
    decided_by: str = Field(description="A person's name, or policy:v<version>")


class DecisionEvent(_Envelope):
    """The act of ``turn`` was decided (or, on a policy turn, the wizard labelled it)."""

    type: Literal["decision"]
    payload: DecisionPayload | TruncatedPayload


class ObservationPayload(_Payload):
    observation: dict[str, Any] = Field(
        description="What the robot reported, as stored: its body without `turn`"
    )
    belief: Marginals = Field(description="Marginals of b_turn")
    done: bool = Field(description="The turn's act ended the dialog")


class ObservationEvent(_Envelope):
    """The robot reported o_turn; the belief is b_turn."""

    type: Literal["observation"]
    payload: ObservationPayload | TruncatedPayload


class LabelPayload(_Payload):
    label: str | None = Field(description="The teacher label now (null: removed)")
    excluded: bool | None = Field(
        default=None, description="Sent when a review changed whether the turn trains"
    )


class LabelEvent(_Envelope):
    """The teacher label of ``turn`` was set, changed or removed."""

    type: Literal["label"]
    payload: LabelPayload | TruncatedPayload


class DialogEndedPayload(_Payload):
    reason: str = Field(description="end_act, requested, or the reason the request gave")


class DialogEndedEvent(_Envelope):
    """The dialog ended at ``turn``."""

    type: Literal["dialog.ended"]
    payload: DialogEndedPayload | TruncatedPayload


class ProposalPayload(_Payload):
    action: str | None = Field(description="The policy's proposed act (null: none yet)")
    confidence: float | None
    deadline: str | None = Field(description="RFC 3339; null: no countdown runs")
    held: bool = Field(description="A wizard stopped the clock")
    waiting_for: Literal["deadline", "confirmation", "wizard"] = Field(
        description="What commits the turn: the deadline, a wizard's confirmation, a wizard"
    )


class ProposalEvent(_Envelope):
    """supervised: what the current turn waits for (``pending`` of GET /dialogs/{id})."""

    type: Literal["proposal"]
    payload: ProposalPayload | TruncatedPayload


class ModePayload(_Payload):
    mode: Literal["wizard", "dagger", "supervised", "autonomous"] = Field(
        description="The mode from ``turn`` on"
    )
    beta: float = Field(description="dagger's β (the stored value in the other modes)")
    previous_mode: str = Field(description="The mode before the switch")


class ModeEvent(_Envelope):
    """A wizard switched the dialog's mode (PATCH /api/v1/dialogs/{id}) from ``turn`` on."""

    type: Literal["mode"]
    payload: ModePayload | TruncatedPayload


class DialogStalePayload(_Payload):
    last_activity_at: str = Field(description="RFC 3339: the robot's last request")
    silent_seconds: float = Field(description="How long the robot has been silent")


class DialogStaleEvent(_Envelope):
    """An open dialog's robot has been silent longer than OZMIMIC_STALE_AFTER_SECONDS."""

    type: Literal["dialog.stale"]
    payload: DialogStalePayload | TruncatedPayload


class ModelActivatedPayload(_Payload):
    version_id: int = Field(description="The version that is active now")
    previous: int | None = Field(description="The version active before (null: unknown)")


class ModelActivatedEvent(_Envelope):
    """A model version became active (never relayed: each replica announces it)."""

    type: Literal["model.activated"]
    payload: ModelActivatedPayload


class LiveEventOut(
    RootModel[
        Annotated[
            DialogOpenedEvent
            | SuggestionEvent
            | DecisionEvent
            | ObservationEvent
            | LabelEvent
            | DialogEndedEvent
            | ProposalEvent
            | ModeEvent
            | DialogStaleEvent
            | ModelActivatedEvent,
            Field(discriminator="type"),
        ]
    ]
):
    """One message of the live event stream."""
