"""`ozmimic robot-sim` against a real server: in autonomous and dagger mode it reports how
often the policy's acts were the scripted wizard's, and that figure is what the server
stored (robot-sim's wizard labels every turn it did not decide); in supervised mode the
proposals it lets run out are committed at their deadline and stay unlabelled."""

from __future__ import annotations

import re
from collections.abc import Callable
from typing import Any

import httpx
import pytest
from tests.fixtures.live_server import LiveServer
from typer.testing import CliRunner

from ozmimic.cli import app as cli_app
from ozmimic.cli.robot_sim import SimulationConfig, SimulationReport, run_simulation
from ozmimic.client import WizardClient

AGREEMENT = re.compile(
    r"agreement of the policy's acts with the scripted polite wizard: "
    r"(?P<value>\d\.\d{3}) \((?P<agreed>\d+) of (?P<turns>\d+) policy turns\)"
)


def _stored_turns(server: LiveServer, dialog_ids: list[int]) -> list[dict[str, Any]]:
    headers = {"Authorization": f"Bearer {server.admin_token}"}
    with httpx.Client(base_url=server.url, headers=headers, timeout=30) as http:
        return [
            turn
            for dialog_id in dialog_ids
            for turn in http.get(f"/api/v1/dialogs/{dialog_id}").json()["turns"]
        ]


def _stored_agreement(server: LiveServer, dialog_ids: list[int]) -> tuple[int, int]:
    """(policy turns whose act equals the wizard's label, policy turns), from the server."""
    policy = [t for t in _stored_turns(server, dialog_ids) if t["source"] == "policy"]
    return sum(t["act"] == t["label"] for t in policy), len(policy)


def _config(server: LiveServer, mode: str, **kwargs: object) -> SimulationConfig:
    values: dict[str, object] = {
        "url": server.url,
        "admin_token": server.admin_token,
        "robots": 1,
        "dialogs_per_robot": 2,
        "mode": mode,
        "robot_prefix": f"sim-{mode}",
    }
    values.update(kwargs)
    return SimulationConfig(**values)  # type: ignore[arg-type]


def test_agreement_line_of_a_report() -> None:
    report = SimulationReport(policy_turns=8, policy_agreed=6)
    assert report.agreement == 0.75
    assert AGREEMENT.fullmatch(report.agreement_line("polite"))
    assert SimulationReport().agreement is None
    assert "no act was the policy's" in SimulationReport().agreement_line("polite")


@pytest.mark.slow
def test_robot_sim_reports_the_policys_agreement_with_its_wizard(
    live_server_factory: Callable[..., LiveServer],
) -> None:
    # A short countdown: the supervised run at the end lets every proposal run out.
    live_server = live_server_factory(OZMIMIC_SUPERVISED_COUNTDOWN_SECONDS="0.3")
    demonstrations = run_simulation(_config(live_server, "wizard", dialogs_per_robot=4))
    assert not demonstrations.errors
    assert demonstrations.policy_turns == 0 and demonstrations.agreement is None
    with WizardClient(live_server.url, live_server.admin_token) as admin:
        assert admin.retrain()["activated"]

    autonomous = run_simulation(_config(live_server, "autonomous", seed=1))
    assert not autonomous.errors
    assert autonomous.policy_turns == autonomous.turns > 0
    assert autonomous.agreement is not None and 0.0 <= autonomous.agreement <= 1.0
    agreed, turns = _stored_agreement(live_server, autonomous.dialog_ids)
    assert (autonomous.policy_agreed, autonomous.policy_turns) == (agreed, turns)

    # The command prints it (dagger with β = 0: the policy decides every turn).
    result = CliRunner().invoke(
        cli_app,
        [
            "robot-sim",
            "--url",
            live_server.url,
            "--token",
            live_server.admin_token,
            "--robots",
            "1",
            "--dialogs",
            "1",
            "--mode",
            "dagger",
            "--beta",
            "0",
            "--seed",
            "2",
        ],
        terminal_width=200,
    )
    assert result.exit_code == 0, result.output
    printed = AGREEMENT.search(" ".join(result.output.split()))  # rich wraps at 80 columns
    assert printed is not None, result.output
    assert 0.0 <= float(printed["value"]) <= 1.0
    assert int(printed["agreed"]) <= int(printed["turns"])
    assert float(printed["value"]) == pytest.approx(
        int(printed["agreed"]) / int(printed["turns"]), abs=5e-4
    )

    # Supervised, the wizard silent on every running countdown: those proposals are
    # committed at their deadline (provenance deadline) and stay unlabelled.
    supervised = run_simulation(_config(live_server, "supervised", silence=1.0, seed=3))
    assert not supervised.errors
    assert supervised.deadline_turns > 0
    assert supervised.policy_turns >= supervised.deadline_turns
    stored = _stored_turns(live_server, supervised.dialog_ids)
    by_deadline = [t for t in stored if t["provenance"] == "deadline"]
    assert len(by_deadline) == supervised.deadline_turns
    assert all(t["label"] is None and t["mode"] == "supervised" for t in by_deadline)
    assert "committed at their deadline, unlabelled" in supervised.agreement_line("polite")
