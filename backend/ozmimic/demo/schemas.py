"""Request and response bodies of the demo visitor."""

from __future__ import annotations

from typing import Literal

from pydantic import BaseModel, ConfigDict, Field

# "model": a visitor sampled from the active θ (teaching mode, paper section 4 step 3).
UserType = Literal["interested", "passive", "chatter", "mixture", "model"]
Mode = Literal["wizard", "dagger", "autonomous"]


class DemoVisitorCreate(BaseModel):
    model_config = ConfigDict(extra="forbid")
    user_type: UserType = Field(default="interested", description="The simulated visitor")
    mode: Mode = Field(default="wizard", description="The dialog's mode")
    beta: float | None = Field(default=None, ge=0.0, le=1.0, description="dagger: β")
    pace_seconds: float = Field(
        default=0.6, ge=0.0, le=10.0, description="How long the robot 'speaks' each act"
    )
    seed: int | None = Field(default=None, ge=0, le=2**31 - 1, description="Visitor RNG seed")


class DemoVisitorOut(BaseModel):
    id: str = Field(description="The demo's id (poll GET /api/v1/demo/visitors/{id})")
    dialog_id: int | None = Field(description="Set once the robot has opened its dialog")
    robot: str
    user_type: UserType
    mode: Mode
    status: Literal["starting", "running", "finished", "failed", "stopped"]
    turns: int = Field(description="Observations posted so far")
    error: str | None = None
