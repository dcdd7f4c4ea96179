"""Make /openapi.json tell the truth about error bodies.

FastAPI documents 422 as ``HTTPValidationError`` (``detail: [ValidationError]``), but our
handlers answer every error as ``ErrorBody``; a client generated from the schema, and
schemathesis, would otherwise be told the wrong shape."""

from __future__ import annotations

from typing import Any

from fastapi import FastAPI
from pydantic import BaseModel, ConfigDict, Field


class FieldProblem(BaseModel):
    field: str
    message: str
    type: str


class ErrorBody(BaseModel):
    """Every error answer: a code, a readable message, the field it is about (if any)."""

    model_config = ConfigDict(extra="allow", title="ErrorBody")
    error: str = Field(description="Machine-readable code, e.g. validation_error, forbidden")
    message: str = Field(description="Readable explanation naming the field")
    field: str | None = Field(description="The request field at fault, if one is")
    detail: str = Field(description="Same as message (for clients expecting FastAPI's key)")
    errors: list[FieldProblem] | None = Field(
        default=None, description="422 only: every problem found"
    )


def document_error_bodies(app: FastAPI) -> None:
    """Replace FastAPI's validation-error component with ``ErrorBody`` in the schema."""
    build = app.openapi

    def openapi() -> dict[str, Any]:
        if app.openapi_schema is not None:
            return app.openapi_schema
        schema = build()
        components = schema.setdefault("components", {}).setdefault("schemas", {})
        error_schema = ErrorBody.model_json_schema(ref_template="#/components/schemas/{model}")
        for name, definition in error_schema.pop("$defs", {}).items():
            components[name] = definition
        components["HTTPValidationError"] = error_schema
        components.pop("ValidationError", None)
        app.openapi_schema = schema
        return schema

    app.openapi = openapi  # type: ignore[method-assign]
