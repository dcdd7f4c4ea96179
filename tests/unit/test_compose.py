"""docker-compose.yml: the services the README promises, wired to commands that exist."""

from __future__ import annotations

import re
from pathlib import Path
from typing import Any

import pytest
import yaml
from typer.testing import CliRunner

from ozmimic.cli import app as cli

ROOT = Path(__file__).resolve().parents[2]
COMPOSE = ROOT / "docker-compose.yml"


@pytest.fixture(scope="module")
def compose() -> dict[str, Any]:
    loaded = yaml.safe_load(COMPOSE.read_text())
    assert isinstance(loaded, dict)
    return loaded


def services(compose: dict[str, Any]) -> dict[str, dict[str, Any]]:
    found = compose["services"]
    assert isinstance(found, dict)
    return found


def commands(compose: dict[str, Any]) -> dict[str, list[str]]:
    return {
        name: [str(part) for part in service["command"]]
        for name, service in services(compose).items()
        if isinstance(service.get("command"), list)
    }


def option(command: list[str], name: str) -> str | None:
    return command[command.index(name) + 1] if name in command else None


def test_compose_runs_database_two_replicas_worker_and_proxy(compose: dict[str, Any]) -> None:
    assert {"db", "api1", "api2", "worker", "proxy"} <= set(services(compose))
    for name, service in services(compose).items():
        assert "image" in service or "build" in service, f"{name} has neither image nor build"
        for dependency in service.get("depends_on", {}) or {}:
            assert dependency in services(compose), f"{name} depends on unknown {dependency}"


def test_replicas_serve_without_scheduler_and_the_worker_retrains(
    compose: dict[str, Any],
) -> None:
    run = commands(compose)
    for replica in ("api1", "api2"):
        assert run[replica][:2] == ["ozmimic", "serve"]
        assert "--no-scheduler" in run[replica], "two schedulers would compete for retrains"
        assert option(run[replica], "--host") == "0.0.0.0"
    assert run["worker"][:2] == ["ozmimic", "worker"]
    # One scheduler in the whole deployment: nothing else runs `serve` with it on.
    serving = [name for name, cmd in run.items() if cmd[:2] == ["ozmimic", "serve"]]
    assert all("--no-scheduler" in run[name] for name in serving)


def test_every_service_of_ozmimic_uses_the_same_postgresql(compose: dict[str, Any]) -> None:
    db_environment = services(compose)["db"]["environment"]
    for name in ("api1", "api2", "worker"):
        environment = services(compose)[name]["environment"]
        url = environment["OZMIMIC_DATABASE_URL"]
        assert url.startswith("postgresql+psycopg://")
        assert "@db:5432/" in url and url.endswith("/" + db_environment["POSTGRES_DB"])
        assert environment["OZMIMIC_ENV"] == "production"


def test_proxy_routes_to_both_replicas_on_their_port(compose: dict[str, Any]) -> None:
    proxy = services(compose)["proxy"]
    mounts = [str(v).split(":") for v in proxy["volumes"]]
    config = next(ROOT / src for src, dst, *_ in mounts if dst.startswith("/etc/nginx"))
    text = config.read_text()
    upstream = re.search(r"upstream\s+(\w+)\s*\{([^}]*)\}", text)
    assert upstream is not None, "no upstream block in the proxy config"
    servers = set(re.findall(r"server\s+([\w.-]+:\d+)\s*;", upstream.group(2)))
    run = commands(compose)
    expected = {f"{name}:{option(run[name], '--port')}" for name in ("api1", "api2")}
    assert servers == expected
    assert re.search(rf"proxy_pass\s+http://{upstream.group(1)}\s*;", text)
    # SSE and long-polls must not be buffered or cut by the proxy.
    assert re.search(r"proxy_buffering\s+off\s*;", text)
    listen = re.search(r"listen\s+(\d+)\s*;", text)
    assert listen is not None
    assert any(str(port).endswith(f":{listen.group(1)}") for port in proxy["ports"])


def test_every_ozmimic_command_in_compose_exists_in_the_cli(compose: dict[str, Any]) -> None:
    run = [cmd for cmd in commands(compose).values() if cmd and cmd[0] == "ozmimic"]
    assert len(run) >= 3
    for command in run:
        result = CliRunner().invoke(cli, [*command[1:], "--help"])
        assert result.exit_code == 0, f"{' '.join(command)}: {result.output}"
        # Every option given in compose is one the command accepts.
        for part in command[1:]:
            if part.startswith("--"):
                assert part in result.output, f"{' '.join(command)}: no option {part}"
