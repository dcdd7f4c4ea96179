"""The dialog domain as the console needs it: acts, shortcuts, panel, variables."""

from __future__ import annotations

from typing import Literal

from pydantic import BaseModel, Field


class SystemActInfo(BaseModel):
    name: str
    action_class: str
    summary: int
    summary_name: str
    label: str
    shortcut: str
    description: str
    supervised: Literal["countdown", "confirm"] = Field(
        description="supervised mode: committed after a countdown, or only on a wizard's click"
    )
    countdown_seconds: float | None = Field(
        description="this act's countdown in supervised mode (the server's setting when null)"
    )


class UserActInfo(BaseModel):
    name: str
    description: str


class SummaryActInfo(BaseModel):
    id: int
    name: str
    description: str


class PanelButtonInfo(BaseModel):
    id: str
    act: str
    text: str
    shortcut: str | None


class PanelGroupInfo(BaseModel):
    title: str
    summary: int | None
    buttons: list[PanelButtonInfo]


class VariableInfo(BaseModel):
    name: str
    kind: str
    states: list[str]
    parents: list[str]


class DomainInfo(BaseModel):
    name: str
    description: str
    end_act: str
    system_acts: list[SystemActInfo]
    user_acts: list[UserActInfo]
    summary_acts: list[SummaryActInfo]
    panel: list[PanelGroupInfo]
    variables: list[VariableInfo]
