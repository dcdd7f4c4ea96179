"""Bodies of the operations endpoints."""

from __future__ import annotations

from typing import Literal

from pydantic import BaseModel, Field


class Readiness(BaseModel):
    """Whether this process can serve turns; only booleans, as it answers without credentials."""

    status: Literal["ready", "not_ready"]
    database: bool = Field(description="A query on the database succeeded")
    model: bool = Field(description="The active model version is loaded")
    message: str | None = Field(default=None, description="Why not ready")
