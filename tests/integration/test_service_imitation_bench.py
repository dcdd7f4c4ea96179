"""Smoke test of bench/service_imitation.py: its protocol through REST against a real server
at tiny sizes, the offline reference, and the report it prints."""

from __future__ import annotations

import dataclasses
import json
import re
from collections.abc import Callable
from pathlib import Path
from typing import Any

import pytest
from bench.imitation.ceiling import CeilingConfig, offline_reference
from bench.imitation.protocol import (
    ProtocolConfig,
    Server,
    expected_calibration_error,
    run_protocol,
)
from bench.service_imitation import Outcome, print_report, write_json
from rich.console import Console
from tests.fixtures.live_server import LiveServer

TINY = ProtocolConfig(
    wizard_dialogs=4, autonomous_dialogs=2, dagger_dialogs=4, retrain_every=2, robots=2
)


def _unit(value: float | None) -> bool:
    return value is not None and 0.0 <= value <= 1.0


def test_expected_calibration_error() -> None:
    assert expected_calibration_error([], []) is None
    assert expected_calibration_error([0.95, 0.95], [True, True]) == pytest.approx(0.05)
    # Two bins: 0.2 said, 1/2 right; 0.9 said, 1/2 right: (0.3 + 0.4) / 2.
    ece = expected_calibration_error([0.2, 0.2, 0.9, 0.9], [True, False, True, False])
    assert ece == pytest.approx(0.35)


@pytest.mark.slow
def test_the_protocol_through_rest_and_its_report(
    live_server_factory: Callable[..., LiveServer], tmp_path: Path
) -> None:
    live = live_server_factory(**TINY.server_env())
    creds = live.credentials
    server = Server(live.url, creds.admin_token, creds.wizard_token, lambda: None, live.log_path)
    result = run_protocol("watcher", 0, TINY, server=server)

    assert result.checks["dialogs"] == 4 + 2 + 4
    assert result.checks["belief_mismatches"] == 0
    assert result.checks["retrain_waits_timed_out"] == 0
    auto = result.autonomous
    assert auto["dialogs"] == 2 and auto["turns"] == auto["policy_turns"] > 0
    # The version the demonstrations trained (or, had the gate refused it, the one before).
    assert auto["demonstrations_learnt"] >= 2
    assert _unit(auto["agreement"]) and _unit(auto["calibration_ece"])
    assert result.dagger_versions, "every E = 2 dagger dialogs the server retrains"
    for version in result.dagger_versions:
        assert version["skipped_seen_turns"] == 0  # never scored on its own data
        assert version["turns"] > 0 and _unit(version["agreement"])
    populations = {p for v in result.dagger_versions for p in v["populations"]}
    assert populations == {"sim", "restless"}  # the visitors change halfway
    assert _unit(result.dagger["agreement"]) and _unit(result.dagger["calibration_ece"])

    reference = offline_reference(
        "watcher", "sim", 0, CeilingConfig(train_dialogs=6, test_dialogs=3, demonstrations=3)
    )
    assert _unit(reference["many"]["agreement"]) and _unit(reference["demonstrations"]["agreement"])

    # A belief wizard's run, for the headline (the same figures under another name).
    belief_run = dataclasses.replace(result, wizard="host", belief_deciding=True)
    outcome = Outcome(TINY, ["host", "watcher"], [0], 1, [belief_run, result], [reference])
    console = Console(record=True, width=200)
    headline = print_report(console, outcome)
    printed = console.export_text()
    assert "watcher, sim visitors: autonomous agreement after 4 demonstrations" in printed
    assert "the best any policy reaches on the same observations" in printed
    assert "host: dagger, each version on the E dialogs after it" in printed
    match = re.fullmatch(
        r"autonomous agreement after 4 demonstrations, mean over the belief-deciding wizards "
        r"\(host\) × seeds 0: (?P<value>\d\.\d{3}) \(goal ≥ 0\.95\)",
        headline,
    )
    assert match is not None, headline
    assert float(match["value"]) == pytest.approx(auto["agreement"], abs=5e-4)

    write_json(tmp_path / "results.json", outcome)
    saved: dict[str, Any] = json.loads((tmp_path / "results.json").read_text())
    assert [r["wizard"] for r in saved["runs"]] == ["host", "watcher"]
    assert saved["config"]["protocol"]["retrain_every"] == 2
