"""Schemathesis against a real server's /openapi.json, on a database with dialogs, turns,
labels, tags, notes and a retrained model version, as an admin (who passes every role
check, so the fuzz reaches every handler) and as a robot (on the routes robots use):

- no 500, and every response (404/409/401 bodies included) has a documented status, its
  documented schema (timestamps are RFC 3339 with a zone), content type and headers;
- a request valid by the schema is not refused as invalid (422), but for the rules a
  schema cannot state (probabilities that sum to 1, a reused Idempotency-Key, the
  contents of an imported file);
- half the generated cases act on what exists (a seeded dialog, turn, version, tag), and a
  stateful run follows the links from ``POST /api/v1/dialogs`` to every route of the dialog.
"""

from __future__ import annotations

import re
from collections.abc import Iterator
from dataclasses import dataclass
from typing import Any

import httpx
import pytest
import schemathesis
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from schemathesis import GenerationMode
from schemathesis.checks import not_a_server_error
from schemathesis.generation.stateful import run_state_machine_as_test
from schemathesis.specs.openapi.checks import (
    content_type_conformance,
    response_headers_conformance,
    response_schema_conformance,
    status_code_conformance,
)
from tests.fixtures.database import sqlite_database
from tests.fixtures.live_server import LiveServer
from tests.fixtures.seeding import seed_accounts
from tests.integration.helpers import run_dialog
from tests.integration.retrain_helpers import record_dialogs, simulated_dialogs

from ozmimic.app import create_app
from ozmimic.auth.deps import RequireRole
from ozmimic.settings import Settings

# Per operation and mode. Hypothesis stops early where the input space is small.
POSITIVE_EXAMPLES = 50
NEGATIVE_EXAMPLES = 25
ROBOT_EXAMPLES = 25
# Operations that cannot be fuzzed blindly: an endless stream, and revoking (which would
# revoke the fuzzer's own token, id 1, and turn every later case into a 401).
NOT_FUZZED = {"streamEvents", "revokeToken"}
# Valid inputs start a polling robot thread each (at most 8 run; the rest are 409s) that
# would load the server for the rest of the fuzz run; a valid role change or deletion
# could disable the fuzzer's own admin (once a fuzzed admin exists), revoking its token:
# only invalid inputs are fuzzed.
NEGATIVE_ONLY = {"startDemoVisitor", "updateUser", "deleteUser"}
# What a schema cannot say, so a schema-valid request may still be refused (422) for it.
UNSTATABLE = re.compile(
    "|".join(
        (
            r"probabilities sum to",  # an n-best list or distribution must sum to 1
            r"appears twice",  # distinct acts in an n-best list
            r"impossible under the model",  # evidence the model gives probability 0
            r"Idempotency-Key was already used",  # the same key for another request
            r"not UTF-8 text",  # an import's file: its bytes,
            r"^line \d+:",  # its JSONL records,
            r"^row \d+:|CSV needs the columns",  # its CSV rows
        )
    )
)
TAG = "gt:museum"


@dataclass(frozen=True)
class Seeded:
    """What exists before the fuzz starts: a positive case may name it in its path."""

    server: LiveServer
    path_values: dict[str, list[Any]]


def _seed(server: LiveServer) -> dict[str, list[Any]]:
    """Dialogs (ended, open, mid-turn), labels, tags, notes and a retrained version 2."""
    creds = server.credentials
    record_dialogs(server.database_url, simulated_dialogs(24))

    def client(token: str) -> httpx.Client:
        headers = {"Authorization": f"Bearer {token}"}
        return httpx.Client(base_url=server.url, headers=headers, timeout=300)

    with (
        client(creds.robot_token) as robot,
        client(creds.wizard_token) as wizard,
        client(creds.admin_token) as admin,
    ):
        played = [run_dialog(robot, wizard, "robot-1", end_at=5 + i)[0] for i in range(2)]
        review = f"/api/v1/review/dialogs/{played[0]}"
        assert admin.post(f"{review}/tags", json={"tag": TAG}).status_code == 200
        assert admin.post(f"{review}/notes", json={"body": "seeded", "turn": 1}).status_code == 201
        relabel = admin.put(f"{review}/turns/1/label", json={"label": "present", "reason": "x"})
        assert relabel.status_code == 200, relabel.text
        decided = robot.post("/api/v1/dialogs", json={"robot": "robot-1"}).json()["id"]
        decision = {"turn": 1, "action": "present"}
        assert wizard.post(f"/api/v1/dialogs/{decided}/decisions", json=decision).is_success
        robot.post("/api/v1/dialogs", json={"robot": "robot-1", "mode": "dagger"})
        retrained = admin.post("/api/v1/models/retrain", json={"activate": True})
        assert retrained.status_code == 200, retrained.text
        dialogs = admin.get("/api/v1/dialogs", params={"limit": 1000}).json()
    return {
        "dialog_id": sorted(d["id"] for d in dialogs),
        "turn": [1, 2, 3],
        "version_id": [1, 2],
        "version": [1, 2],
        "tag": [TAG],
    }


@pytest.fixture(scope="module")
def seeded(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Seeded]:
    directory = tmp_path_factory.mktemp("fuzz")
    with sqlite_database(directory) as url:
        server = LiveServer(
            url,
            seed_accounts(url),
            directory / "server.log",
            # Long-polls would make each next-action case wait; retrains stay manual and
            # run in a thread (no retrain process to start for the seeding's one).
            extra_env={
                "OZMIMIC_MAX_WAIT_SECONDS": "0.2",
                "OZMIMIC_RETRAIN_EVERY_DIALOGS": "0",
                "OZMIMIC_RETRAIN_EXECUTOR": "thread",
                "OZMIMIC_LOG_LEVEL": "WARNING",
                "OZMIMIC_LOGIN_MAX_FAILURES": "1000000",
            },
        )
        server.start()
        try:
            yield Seeded(server, _seed(server))
        finally:
            server.stop()


@pytest.fixture(scope="module")
def api_schema(seeded: Seeded) -> Any:
    headers = {"Authorization": f"Bearer {seeded.server.admin_token}"}
    # The schema is fetched from the running server, as a robot's developer would: with
    # the acts of the domain it loaded.
    schema = schemathesis.openapi.from_url(f"{seeded.server.url}/openapi.json", headers=headers)
    schema.config.update(base_url=seeded.server.url, headers=headers)
    return schema


@schemathesis.check
def accepted_unless_unstatable(ctx: Any, response: Any, case: Any) -> bool | None:
    """A schema-valid request is not refused as invalid, but for what no schema can state."""
    meta = case.meta
    if meta is None or not meta.generation.mode.is_positive or response.status_code != 422:
        return None
    message = str(response.json().get("message", ""))
    if UNSTATABLE.search(message):
        return None
    raise AssertionError(f"schema-valid request refused: {message}")


CHECKS = [
    not_a_server_error,
    status_code_conformance,
    content_type_conformance,
    response_headers_conformance,
    response_schema_conformance,
    accepted_unless_unstatable,
]


def _robot_operations(app: Any) -> set[str]:
    """Operations whose role checks admit a robot token."""
    from fastapi.routing import APIRoute, iter_route_contexts

    def roles(dependant: Any) -> set[str] | None:
        found: set[str] | None = None
        for dependency in dependant.dependencies:
            if isinstance(dependency.call, RequireRole):
                found = (found or set()) | set(dependency.call.roles)
            inner = roles(dependency)
            if inner is not None:
                found = (found or set()) | inner
        return found

    robots = set()
    for context in iter_route_contexts(app.routes):
        route = context.original_route
        if isinstance(route, APIRoute) and route.include_in_schema:
            admitted = roles(route.dependant)
            if admitted is not None and "robot" in admitted:
                robots.add(str(route.operation_id))
    return robots


def _cases() -> list[tuple[str, GenerationMode, str]]:
    """(operation, mode, caller) triples; negative only where there is an input to get wrong."""
    app = create_app(Settings(env="test", database_url="sqlite:///:memory:"))
    robots = _robot_operations(app)
    cases = []
    for item in app.openapi()["paths"].values():
        for op in item.values():
            operation_id = op["operationId"]
            if operation_id in NOT_FUZZED:
                continue
            if operation_id not in NEGATIVE_ONLY:
                cases.append((operation_id, GenerationMode.POSITIVE, "admin"))
                if operation_id in robots:
                    cases.append((operation_id, GenerationMode.POSITIVE, "robot"))
            if op.get("parameters") or op.get("requestBody"):
                cases.append((operation_id, GenerationMode.NEGATIVE, "admin"))
    return sorted(cases, key=lambda c: (c[0], c[1].value, c[2]))


def _on_what_exists(strategy: Any, values: dict[str, list[Any]]) -> Any:
    """About half the cases name a seeded dialog, turn, version or tag in their path."""

    @st.composite
    def cases(draw: st.DrawFn) -> Any:
        case = draw(strategy)
        if case.path_parameters and draw(st.booleans()):
            for name in list(case.path_parameters):
                if name in values:
                    case.path_parameters[name] = draw(st.sampled_from(values[name]))
        return case

    return cases()


FUZZ_SETTINGS = {
    "deadline": None,
    "derandomize": True,
    "database": None,
    "suppress_health_check": list(HealthCheck),
}


@pytest.mark.slow
@pytest.mark.parametrize(("operation_id", "mode", "caller"), _cases())
def test_no_500_and_every_response_is_documented(
    api_schema: Any, seeded: Seeded, operation_id: str, mode: GenerationMode, caller: str
) -> None:
    operation = api_schema.find_operation_by_id(operation_id)
    creds = seeded.server.credentials
    token = creds.admin_token if caller == "admin" else creds.robot_token
    headers = {"Authorization": f"Bearer {token}"}
    strategy = operation.as_strategy(mode)
    if mode is GenerationMode.POSITIVE:
        strategy = _on_what_exists(strategy, seeded.path_values)
        examples = POSITIVE_EXAMPLES if caller == "admin" else ROBOT_EXAMPLES
    else:
        examples = NEGATIVE_EXAMPLES

    @given(case=strategy)
    @settings(max_examples=examples, **FUZZ_SETTINGS)
    def run(case: Any) -> None:
        case.call_and_validate(headers=headers, checks=CHECKS, timeout=30)

    run()


@pytest.mark.slow
def test_following_the_links_of_a_new_dialog(api_schema: Any) -> None:
    """Stateful: dialogs opened by the fuzzer, then its links (decide, observe, label,
    review, end…) with the dialog's own id and turn."""
    linked = api_schema.exclude(operation_id=sorted(NOT_FUZZED | NEGATIVE_ONLY))
    answered: set[str] = set()  # operations that answered 2xx for a dialog the fuzzer made

    class Links(linked.as_state_machine()):  # type: ignore[misc]
        def validate_response(self, response: Any, case: Any, **kwargs: Any) -> None:
            if response.status_code < 300 and "dialog_id" in (case.path_parameters or {}):
                answered.add(case.operation.definition.raw.get("operationId", ""))
            case.validate_response(response, checks=CHECKS, transport_kwargs=kwargs)

    run_state_machine_as_test(
        Links,
        settings=settings(max_examples=20, stateful_step_count=8, **FUZZ_SETTINGS),
    )
    # The links gave real ids: the dialog's own routes answered, not just 404s.
    assert {"getDialog", "replayDialog"} <= answered and len(answered) >= 6, answered
