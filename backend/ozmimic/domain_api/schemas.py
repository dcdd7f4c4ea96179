"""The dialog domain as the console needs it: acts, shortcuts, panel, variables."""

from __future__ import annotations

from pydantic import BaseModel


class SystemActInfo(BaseModel):
    name: str
    action_class: str
    summary: int
    summary_name: str
    label: str
    shortcut: str
    description: str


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
