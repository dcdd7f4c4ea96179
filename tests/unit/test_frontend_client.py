"""The console's checks inside pytest: Vitest, `tsc --noEmit`, and the generated client's
staleness against the schema the running code produces."""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
FRONTEND = ROOT / "frontend"
SNAPSHOT = FRONTEND / "openapi.json"
SCHEMA_TS = FRONTEND / "src" / "shared" / "api" / "schema.d.ts"
NODE_MODULES = FRONTEND / "node_modules"
OPENAPI_TYPESCRIPT = NODE_MODULES / ".bin" / "openapi-typescript"

sys.path.insert(0, str(FRONTEND / "scripts"))
from dump_openapi import console_openapi  # noqa: E402

# Node: Vitest, tsc and openapi-typescript.
pytestmark = pytest.mark.slow


def _run(*command: str | Path, cwd: Path = FRONTEND, timeout: int = 300) -> str:
    completed = subprocess.run(
        [str(c) for c in command],
        cwd=cwd,
        capture_output=True,
        text=True,
        timeout=timeout,
    )
    output = completed.stdout + completed.stderr
    assert completed.returncode == 0, f"{' '.join(map(str, command))} failed:\n{output}"
    return output


@pytest.fixture(scope="module")
def npm() -> str:
    found = shutil.which("npm")
    assert found, "npm is needed for the console's tests (Node 20 ships it)"
    assert NODE_MODULES.is_dir(), "install the console's packages first: make frontend"
    return found


def test_vitest_state_logic_passes(npm: str) -> None:
    output = _run(npm, "test", "--", "--reporter=dot")
    assert "passed" in output


def test_typescript_is_clean(npm: str) -> None:
    _run("npx", "--no-install", "tsc", "--noEmit")


def test_committed_openapi_snapshot_matches_the_running_code() -> None:
    committed = json.loads(SNAPSHOT.read_text())
    current = console_openapi()
    assert committed == current, (
        "frontend/openapi.json is stale: run `cd frontend && npm run gen:api` and commit "
        "openapi.json and src/shared/api/schema.d.ts"
    )


def test_committed_typescript_client_matches_the_snapshot(tmp_path: Path, npm: str) -> None:
    generated = tmp_path / "schema.d.ts"
    _run(
        OPENAPI_TYPESCRIPT,
        SNAPSHOT,
        "--default-non-nullable",
        "false",
        "-o",
        generated,
    )
    assert generated.read_text() == SCHEMA_TS.read_text(), (
        "src/shared/api/schema.d.ts is stale: run `cd frontend && npm run gen:api`"
    )
