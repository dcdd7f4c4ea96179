"""Make /openapi.json tell the truth: what the API enforces and what it answers.

FastAPI's own document says too little, so a client generated from it (and schemathesis)
would send requests the API refuses and be surprised by answers it gives:

- errors: FastAPI documents 422 as ``HTTPValidationError`` (``detail: [ValidationError]``),
  but every error is answered as ``ErrorBody``; and the 401/403/404/409/413/503/… that the
  routes really return are listed per operation (``Retry-After`` where it is sent);
- requests: bounds the validators enforce (probabilities in [0, 1], list and map sizes),
  what an ``Idempotency-Key`` may hold;
- links: from ``POST /api/v1/dialogs`` to every operation that takes its id, so a
  stateful fuzzer (or a reader) follows a real dialog;
- the loaded domain: the acts, user acts and observation values a request may name are
  enums of the domain the server runs (``OZMIMIC_DOMAIN`` is chosen at start), added to the
  served document only (``served_openapi``). ``app.openapi()`` stays domain-independent:
  the console's typed client is generated from it and takes its acts from /api/v1/domain.
"""

from __future__ import annotations

import copy
from collections.abc import Iterator
from typing import Any

from fastapi import FastAPI
from pydantic import BaseModel, ConfigDict, Field

from ozmimic.domain import Domain

ERROR_REF = "#/components/schemas/ErrorBody"
# Operations that answer without credentials (/ready: from loopback).
PUBLIC = frozenset({"getHealth", "login"})
# Never refused by overload or the database: liveness and the metrics scrape.
NEVER_UNAVAILABLE = frozenset({"getHealth", "getMetrics", "getReadiness"})
# GET operations whose answer depends on state beyond their own lookup.
EXTRA_STATUSES: dict[str, tuple[int, ...]] = {
    "login": (401, 429),
    "getReadiness": (401,),
    "getCounterfactual": (404, 409),
    "getNextAction": (409,),
    "getVersionMetrics": (409,),
    "compareVersionMetrics": (404, 409),  # an unknown version; one without a policy
    "listUnlabeledTurns": (404,),  # an unknown dialog_id
    "getAgreement": (409,),
    "getAccuracyHistory": (404,),
    "exportModel": (404,),
    "createToken": (404,),
}
# The live event stream (Server-Sent Events).
EVENT_STREAM = "streamEvents"
# Operations whose path names a dialog: targets of the links from createDialog.
DIALOG_ID = "dialog_id"

RETRY_AFTER = {
    "Retry-After": {
        "description": "Seconds to wait before retrying",
        "required": True,
        "schema": {"type": "integer", "minimum": 0},
    }
}
DESCRIPTIONS = {
    400: "The body could not be parsed (not JSON, or not in the declared encoding)",
    401: (
        "No credentials; or an unknown, revoked or ownerless bearer token (its owner "
        "disabled, deleted or moved to another role); or an ended session"
    ),
    403: (
        "Authenticated, but this role or robot may not do this (or a cookie request without "
        "X-CSRF-Token)"
    ),
    404: "What the path (or a query parameter) names does not exist",
    409: (
        "Conflicts with the current state (e.g. not the current turn, the dialog has ended, "
        "the last admin) or with a concurrent change: fetch and retry"
    ),
    413: "The body is larger than allowed (OZMIMIC_MAX_BODY_BYTES; imports: _IMPORT_MAX_BYTES)",
    422: "A value is invalid; `message` and `errors` name the field",
    429: "Too many failed logins; wait Retry-After seconds",
    503: (
        "Overloaded (more requests in progress than this process admits), the database "
        "unreachable or busy, or the server shutting down: nothing was done; retry after "
        "Retry-After seconds"
    ),
    507: "The database cannot write (disk full or read-only); nothing was stored",
}
WITH_RETRY_AFTER = frozenset({429, 503})
# What an Idempotency-Key may be: printable ASCII, not blank (the server strips spaces).
IDEMPOTENCY_KEY = {
    "type": "string",
    "minLength": 1,
    "maxLength": 200,
    "pattern": r"^[ -~]*[!-~][ -~]*$",
}
PROBABILITY = {"type": "number", "minimum": 0.0, "maximum": 1.0}
INT64_MAX = 2**63 - 1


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


def _operations(schema: dict[str, Any]) -> Iterator[tuple[str, str, dict[str, Any]]]:
    for path, item in schema.get("paths", {}).items():
        for method, operation in item.items():
            if isinstance(operation, dict) and "responses" in operation:
                yield path, method, operation


def _replace_refs(node: Any, old: str, new: str) -> None:
    if isinstance(node, dict):
        if node.get("$ref") == old:
            node["$ref"] = new
        for value in node.values():
            _replace_refs(value, old, new)
    elif isinstance(node, list):
        for value in node:
            _replace_refs(value, old, new)


def _error_component(schema: dict[str, Any]) -> None:
    components = schema.setdefault("components", {}).setdefault("schemas", {})
    error_schema = ErrorBody.model_json_schema(ref_template="#/components/schemas/{model}")
    for name, definition in error_schema.pop("$defs", {}).items():
        components[name] = definition
    components["ErrorBody"] = error_schema
    components.pop("HTTPValidationError", None)
    components.pop("ValidationError", None)
    _replace_refs(schema["paths"], "#/components/schemas/HTTPValidationError", ERROR_REF)


def _statuses(method: str, operation: dict[str, Any]) -> set[int]:
    operation_id = operation.get("operationId", "")
    parameters = operation.get("parameters", [])
    writes = method != "get"
    statuses = set(EXTRA_STATUSES.get(operation_id, ()))
    if operation_id not in PUBLIC and operation_id != "getReadiness":
        statuses |= {401, 403}
    if parameters or "requestBody" in operation:
        statuses.add(422)
    if any(p.get("in") == "path" for p in parameters):
        statuses.add(404)
    if writes:
        statuses |= {413, 507}
        if operation_id not in PUBLIC:
            statuses.add(409)  # also any write meeting a concurrent one (IntegrityError)
    if "requestBody" in operation:
        statuses.add(400)  # a body that is not JSON, or not multipart, as declared
    if operation_id not in NEVER_UNAVAILABLE:
        statuses.add(503)
    return statuses


def _document_errors(schema: dict[str, Any]) -> None:
    for _, method, operation in _operations(schema):
        responses = operation["responses"]
        for status in sorted(_statuses(method, operation)):
            if str(status) in responses and status != 422:
                continue
            response: dict[str, Any] = {
                "description": DESCRIPTIONS[status],
                "content": {"application/json": {"schema": {"$ref": ERROR_REF}}},
            }
            if status in WITH_RETRY_AFTER:
                response["headers"] = copy.deepcopy(RETRY_AFTER)
            responses[str(status)] = response


def _component(schema: dict[str, Any], name: str) -> dict[str, Any]:
    try:
        component: dict[str, Any] = schema["components"]["schemas"][name]
    except KeyError as error:
        # Renamed? Then what ozmimic.ops.openapi adds to it must follow, or the document lies.
        message = f"ozmimic.ops.openapi documents {name}, which is not in the schema"
        raise RuntimeError(message) from error
    return component


def _property(schema: dict[str, Any], component: str, name: str) -> dict[str, Any]:
    properties = _component(schema, component).get("properties", {})
    if name not in properties:
        raise RuntimeError(f"ozmimic.ops.openapi documents {component}.{name}, which is gone")
    prop: dict[str, Any] = properties[name]
    return prop


def _branches(prop: dict[str, Any]) -> list[dict[str, Any]]:
    branches: list[dict[str, Any]] = prop.get("anyOf", [prop])
    return branches


def _branch(prop: dict[str, Any], json_type: str) -> dict[str, Any]:
    for branch in _branches(prop):
        if branch.get("type") == json_type:
            return branch
    raise RuntimeError(f"ozmimic.ops.openapi expected a {json_type} in {prop.get('title')}")


def _parameter(operation: dict[str, Any], name: str) -> dict[str, Any]:
    for parameter in operation.get("parameters", []):
        if parameter["name"] == name:
            found: dict[str, Any] = parameter
            return found
    raise RuntimeError(f"ozmimic.ops.openapi documents parameter {name} of {operation}")


def _bound_integers(node: Any, components: dict[str, Any], seen: set[str]) -> None:
    """Integers of a request without bounds get the database's (64-bit signed): a larger
    number can be neither stored nor compared with, and is refused (422)."""
    if isinstance(node, list):
        for item in node:
            _bound_integers(item, components, seen)
        return
    if not isinstance(node, dict):
        return
    ref = node.get("$ref")
    if isinstance(ref, str) and ref.startswith("#/components/schemas/"):
        name = ref.rsplit("/", 1)[1]
        if name not in seen:
            seen.add(name)
            _bound_integers(components.get(name), components, seen)
        return
    if node.get("type") == "integer":
        node.setdefault("maximum", INT64_MAX)
        node.setdefault("minimum", -INT64_MAX - 1)
    for key, value in node.items():
        if key != "$ref":
            _bound_integers(value, components, seen)


def _document_requests(schema: dict[str, Any]) -> None:
    """Bounds the validators enforce but pydantic does not put in the schema."""
    components = schema.get("components", {}).get("schemas", {})
    seen: set[str] = set()
    for _, _, operation in _operations(schema):
        for parameter in operation.get("parameters", []):
            if parameter["name"] == "Idempotency-Key":
                parameter["schema"] = {**IDEMPOTENCY_KEY, "description": parameter["description"]}
            _bound_integers(parameter.get("schema"), components, seen)
        _bound_integers(operation.get("requestBody"), components, seen)
    attention = _property(schema, "ObservationIn", "attention")
    _branch(attention, "number").update(PROBABILITY)
    nbest = _branch(_property(schema, "ObservationIn", "user_act"), "array")
    nbest.update(minItems=1, maxItems=64)
    nbest["description"] = "Hypotheses with distinct acts whose p sum to 1 (± 0.001)"
    for name in ("o_more", "o_quest"):
        distribution = _branch(_property(schema, "ObservationIn", name), "object")
        distribution.update(minProperties=1, maxProperties=64)
        distribution["additionalProperties"] = dict(PROBABILITY)
        distribution["description"] = "A distribution over the values, summing to 1 (± 0.001)"
    for body in ("Body_importDialogsJsonl", "Body_importWozCsv"):
        file = _property(schema, body, "file")
        # A file part (with a filename) of text: anything but UTF-8 is refused (422).
        file["contentMediaType"] = "text/plain; charset=utf-8"
        file["description"] = "UTF-8 text, at most OZMIMIC_IMPORT_MAX_BYTES (256 MiB by default)"
    for _, _, operation in _operations(schema):
        if operation.get("operationId") in ("importDialogsJsonl", "importWozCsv"):
            form = operation["requestBody"]["content"]["multipart/form-data"]
            form["encoding"] = {"file": {"contentType": "text/plain; charset=utf-8"}}
    # A robot token is bound to a robot and to no person; any other token to no robot.
    _component(schema, "TokenCreate")["allOf"] = [
        {
            "if": {"properties": {"role": {"const": "robot"}}, "required": ["role"]},
            "then": {
                "required": ["robot"],
                "properties": {"robot": {"type": "string"}, "user": {"type": "null"}},
            },
            "else": {"properties": {"robot": {"type": "null"}}},
        }
    ]


def _document_links(schema: dict[str, Any]) -> None:
    created = next(
        op for _, _, op in _operations(schema) if op.get("operationId") == "createDialog"
    )
    links: dict[str, Any] = {}
    for path, _, operation in _operations(schema):
        names = {p["name"] for p in operation.get("parameters", []) if p.get("in") == "path"}
        if DIALOG_ID not in names or operation.get("operationId") == "createDialog":
            continue
        parameters = {DIALOG_ID: "$response.body#/id"}
        if "turn" in names:
            parameters["turn"] = "$response.body#/turn"
        if not names <= set(parameters):
            continue  # needs a value the new dialog does not give (e.g. a tag)
        operation_id = operation["operationId"]
        links[operation_id] = {
            "operationId": operation_id,
            "parameters": parameters,
            "description": f"The new dialog ({path})",
        }
    created["responses"]["201"]["links"] = links


def _document_event_stream(schema: dict[str, Any]) -> None:
    """The live stream's messages: SSE with an ``id`` and ``data``, the data one
    ``LiveEventOut`` as JSON (FastAPI lists the route's model as a JSON body)."""
    for _, _, operation in _operations(schema):
        if operation.get("operationId") != EVENT_STREAM:
            continue
        answer = operation["responses"]["200"]
        event = answer.pop("content")["application/json"]["schema"]
        message = {
            "type": "object",
            "required": ["id", "data"],
            "properties": {
                "id": {"type": "string", "description": "Resume after it with Last-Event-ID"},
                "data": {
                    "type": "string",
                    "contentMediaType": "application/json",
                    "contentSchema": event,
                },
            },
        }
        answer["content"] = {"text/event-stream": {"itemSchema": message}}


def document_api(app: FastAPI) -> None:
    """Wrap ``app.openapi`` so the document says what the API enforces and answers."""
    build = app.openapi

    def openapi() -> dict[str, Any]:
        if app.openapi_schema is not None:
            return app.openapi_schema
        schema = build()
        _error_component(schema)
        _document_errors(schema)
        _document_requests(schema)
        _document_links(schema)
        _document_event_stream(schema)
        app.openapi_schema = schema
        return schema

    app.openapi = openapi  # type: ignore[method-assign]


def with_domain(schema: dict[str, Any], domain: Domain, teachers: list[str]) -> dict[str, Any]:
    """A copy of ``schema`` naming the acts and values of ``domain`` as enums."""
    served = copy.deepcopy(schema)
    acts = list(domain.system_act_names)
    user_acts = list(domain.user_act_names)
    _property(served, "DecisionIn", "action").update(enum=acts)
    for component in ("LabelIn", "TurnLabelIn"):
        _branch(_property(served, component, "label"), "string")["enum"] = acts
    _property(served, "UserActProbability", "act").update(enum=user_acts)
    _branch(_property(served, "ObservationIn", "user_act"), "string")["enum"] = user_acts
    for name in ("o_more", "o_quest"):
        states = list(domain.variables[name].states)
        observed = _property(served, "ObservationIn", name)
        _branch(observed, "string")["enum"] = states
        distribution = _branch(observed, "object")
        distribution["properties"] = {state: dict(PROBABILITY) for state in states}
        distribution["additionalProperties"] = False
        distribution["maxProperties"] = len(states)
    for _, _, operation in _operations(served):
        if operation.get("operationId") == "getCounterfactual":
            teacher = _parameter(operation, "teacher")
            _branch(teacher["schema"], "string")["enum"] = teachers
    return served


def served_openapi(app: FastAPI, domain: Domain) -> dict[str, Any]:
    """What /openapi.json answers: ``app.openapi()`` with the loaded domain's enums."""
    cached: dict[str, Any] | None = getattr(app.state, "served_openapi", None)
    if cached is None:
        from ozmimic.policy import TEACHERS

        cached = with_domain(app.openapi(), domain, sorted(TEACHERS))
        app.state.served_openapi = cached
    return cached
