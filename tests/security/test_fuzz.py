"""Schemathesis against a real server's /openapi.json, authenticated as admin (who passes
every role check, so the fuzz reaches every handler): no 500, and every response matches
its documented schema and content type."""

from __future__ import annotations

from collections.abc import Iterator
from typing import Any

import pytest
import schemathesis
from hypothesis import HealthCheck, given, settings
from schemathesis import GenerationMode
from schemathesis.checks import not_a_server_error
from schemathesis.specs.openapi.checks import (
    content_type_conformance,
    response_schema_conformance,
)
from tests.fixtures.database import sqlite_database
from tests.fixtures.live_server import LiveServer
from tests.fixtures.seeding import seed_accounts

from ozmimic.app import create_app
from ozmimic.settings import Settings

# Per operation and mode. Hypothesis stops early where the input space is small.
POSITIVE_EXAMPLES = 60
NEGATIVE_EXAMPLES = 30
# Operations that cannot be fuzzed blindly: an endless stream, and revoking (which would
# revoke the fuzzer's own token, id 1, and turn every later case into a 401).
NOT_FUZZED = {"streamEvents", "revokeToken"}
# Valid inputs start a polling robot thread each (at most 8 run; the rest are 409s) that
# would load the server for the rest of the fuzz run; a valid role change or deletion
# could disable the fuzzer's own admin (once a fuzzed admin exists), revoking its token:
# only invalid inputs are fuzzed.
NEGATIVE_ONLY = {"startDemoVisitor", "updateUser", "deleteUser"}


@pytest.fixture(scope="module")
def fuzz_server(tmp_path_factory: pytest.TempPathFactory) -> Iterator[LiveServer]:
    directory = tmp_path_factory.mktemp("fuzz")
    with sqlite_database(directory) as url:
        server = LiveServer(
            url,
            seed_accounts(url),
            directory / "server.log",
            # Long-polls would make each next-action case wait; retrains stay manual.
            extra_env={
                "OZMIMIC_MAX_WAIT_SECONDS": "0.2",
                "OZMIMIC_RETRAIN_EVERY_DIALOGS": "0",
                "OZMIMIC_LOG_LEVEL": "WARNING",
                "OZMIMIC_LOGIN_MAX_FAILURES": "1000000",
            },
        )
        server.start()
        try:
            yield server
        finally:
            server.stop()


@pytest.fixture(scope="module")
def api_schema(fuzz_server: LiveServer) -> Any:
    headers = {"Authorization": f"Bearer {fuzz_server.admin_token}"}
    # The schema is fetched from the running server, as a robot's developer would.
    schema = schemathesis.openapi.from_url(f"{fuzz_server.url}/openapi.json", headers=headers)
    schema.config.update(base_url=fuzz_server.url, headers=headers)
    return schema


def _cases() -> list[tuple[str, GenerationMode]]:
    """(operation, mode) pairs; negative only where there is an input to get wrong."""
    app = create_app(Settings(env="test", database_url="sqlite:///:memory:"))
    cases = []
    for item in app.openapi()["paths"].values():
        for op in item.values():
            if op["operationId"] in NOT_FUZZED:
                continue
            if op["operationId"] not in NEGATIVE_ONLY:
                cases.append((op["operationId"], GenerationMode.POSITIVE))
            if op.get("parameters") or op.get("requestBody"):
                cases.append((op["operationId"], GenerationMode.NEGATIVE))
    return sorted(cases)


@pytest.mark.slow
@pytest.mark.parametrize(("operation_id", "mode"), _cases())
def test_no_500_and_every_response_matches_its_schema(
    api_schema: Any, fuzz_server: LiveServer, operation_id: str, mode: GenerationMode
) -> None:
    operation = api_schema.find_operation_by_id(operation_id)
    headers = {"Authorization": f"Bearer {fuzz_server.admin_token}"}
    examples = POSITIVE_EXAMPLES if mode is GenerationMode.POSITIVE else NEGATIVE_EXAMPLES

    @given(case=operation.as_strategy(mode))
    @settings(
        max_examples=examples,
        deadline=None,
        derandomize=True,
        database=None,
        suppress_health_check=list(HealthCheck),
    )
    def run(case: Any) -> None:
        case.call_and_validate(
            headers=headers,
            checks=[not_a_server_error, response_schema_conformance, content_type_conformance],
            timeout=30,
        )

    run()
