import pytest
from typer.testing import CliRunner

from ozmimic import __version__
from ozmimic.cli import app


def test_version_command_prints_package_version() -> None:
    result = CliRunner().invoke(app, ["version"])
    assert result.exit_code == 0
    assert result.stdout.strip() == __version__


@pytest.mark.slow
def test_every_command_has_help() -> None:
    """Every command and sub-command answers --help with its own description."""
    from typing import Any

    import typer.main

    root = typer.main.get_command(app)
    paths: list[list[str]] = []

    # typer vendors its own click, so groups are recognised by their sub-commands.
    def walk(group: Any, prefix: list[str]) -> None:
        for name, command in group.commands.items():
            paths.append([*prefix, name])
            if hasattr(command, "commands"):
                walk(command, [*prefix, name])

    walk(root, [])
    assert ["experiment", "paper"] in paths
    assert ["serve"] in paths
    runner = CliRunner()
    for path in paths:
        result = runner.invoke(app, [*path, "--help"])
        assert result.exit_code == 0, (path, result.output)
        assert "Usage" in result.output
