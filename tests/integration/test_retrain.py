"""The retrain job on a real database (SQLite and PostgreSQL): window, gate, store, rollback."""

from __future__ import annotations

import random
from collections.abc import Iterator

import pytest
from sqlalchemy import select
from tests.fixtures.app import make_settings
from tests.integration.retrain_helpers import record_dialogs, seeded_runtime, simulated_dialogs
from typer.testing import CliRunner

from ozmimic.app import build_runtime
from ozmimic.app.runtime import Runtime
from ozmimic.cli import app as cli
from ozmimic.orm import ActiveModel, ModelVersion
from ozmimic.registry.service import ensure_handcrafted_model
from ozmimic.retraining import RetrainJob, RetrainLock, RetrainRunner

HOLDOUT_EVERY = 4


@pytest.fixture
def runtime(database_url: str) -> Iterator[Runtime]:
    with seeded_runtime(
        database_url,
        retrain_horizon=40,
        retrain_holdout_every=HOLDOUT_EVERY,
        regression_tolerance=0.05,
    ) as runtime:
        yield runtime


def runner_of(runtime: Runtime) -> RetrainRunner:
    return RetrainRunner(runtime.settings, runtime.engine, runtime.domain)


def versions(runtime: Runtime) -> list[ModelVersion]:
    with runtime.read_sessionmaker() as session:
        return list(session.scalars(select(ModelVersion).order_by(ModelVersion.id)))


def active_id(runtime: Runtime) -> int:
    with runtime.read_sessionmaker() as session:
        return int(session.scalar(select(ActiveModel.model_version_id)) or 0)


def test_retrain_stores_an_activated_version_with_window_metrics_and_timings(
    runtime: Runtime,
) -> None:
    ids = record_dialogs(runtime.settings.database_url, simulated_dialogs(30, seed=1))
    outcome = runner_of(runtime).run(RetrainJob(trigger="test"))
    assert outcome.status == "activated", outcome.reason
    version = versions(runtime)[-1]
    assert active_id(runtime) == version.id == outcome.version_id == 2
    assert version.source == "retrain" and version.trigger == "test" and version.parent_id == 1
    assert version.data_window == ids
    assert version.policy is not None
    # EM's θ acts only if the policy agrees with the wizards no worse under it.
    choice = version.metrics["theta_choice"]
    assert choice["chosen"] in ("em", "kept") and choice["em_accuracy"] is not None
    assert (version.theta != versions(runtime)[0].theta) == (choice["chosen"] == "em")
    if choice["chosen"] == "em":
        assert choice["em_accuracy"] >= choice["kept_accuracy"]
    held_out = [i for i in ids if i % HOLDOUT_EVERY == 0]
    assert version.metrics["n_held_out_dialogs"] == len(held_out)
    assert version.metrics["n_train_dialogs"] == len(ids) - len(held_out)
    assert 0.5 < version.metrics["held_out_accuracy"] <= 1.0
    assert version.gate["decision"] == "accepted" and version.gate["compared_with"] == 1
    assert version.timings["total_seconds"] >= version.timings["em_seconds"] > 0
    assert version.iteration == 1 and version.ended_total == 30
    # until_full: β stays β_1 while the window holds fewer than H dialogs.
    assert version.dagger_beta == runtime.settings.beta_initial


def test_the_model_cache_is_told_as_the_activation_commits(runtime: Runtime) -> None:
    """Told in the committing transaction's thread, once the version is active, before the
    run returns: a turn that sees the new version listed must not get the old one."""
    record_dialogs(runtime.settings.database_url, simulated_dialogs(30, seed=1))
    seen: list[int] = []
    runner = RetrainRunner(
        runtime.settings,
        runtime.engine,
        runtime.domain,
        on_activated=lambda: seen.append(active_id(runtime)),
    )
    outcome = runner.run(RetrainJob(trigger="test"))
    assert outcome.status == "activated", outcome.reason
    assert seen == [outcome.version_id]
    stored_only = runner.run(RetrainJob(trigger="test", activate=False))
    assert stored_only.status == "stored", stored_only.reason
    assert seen == [outcome.version_id]


def test_horizon_bounds_the_window_to_the_last_h_ended_dialogs(runtime: Runtime) -> None:
    url = runtime.settings.database_url
    ids = record_dialogs(url, simulated_dialogs(50, seed=2))
    outcome = runner_of(runtime).run(RetrainJob(trigger="test", horizon=12))
    assert outcome.status == "activated", outcome.reason
    version = versions(runtime)[-1]
    assert version.data_window == ids[-12:]
    assert version.n_dialogs == 12
    # A window of H dialogs is full: the until_full schedule turns β to 0.
    assert version.dagger_beta == 0.0


def test_candidate_that_regresses_on_held_out_teacher_data_is_stored_not_activated(
    runtime: Runtime,
) -> None:
    url = runtime.settings.database_url
    record_dialogs(url, simulated_dialogs(40, seed=3))
    first = runner_of(runtime).run(RetrainJob(trigger="test"))
    assert first.status == "activated"
    # A sloppy wizard: labels of the training dialogs are scrambled, the held-out ones not.
    acts = list(runtime.domain.system_act_names)
    rng = random.Random(0)

    def scramble(dialog_id: int, _turn: int, label: str | None) -> str | None:
        return label if dialog_id % HOLDOUT_EVERY == 0 else rng.choice(acts)

    record_dialogs(url, simulated_dialogs(40, seed=4), relabel=scramble)
    outcome = runner_of(runtime).run(RetrainJob(trigger="test"))
    assert outcome.status == "stored", outcome.reason
    candidate = versions(runtime)[-1]
    assert active_id(runtime) == first.version_id != candidate.id
    assert candidate.gate["decision"] == "rejected"
    assert (
        candidate.gate["candidate_accuracy"]
        < candidate.gate["active_accuracy"] - runtime.settings.regression_tolerance
    )
    assert "regression" in candidate.note and "regression" in outcome.reason


def test_any_version_can_be_activated_again_through_api_and_cli(
    runtime: Runtime, database_url: str, monkeypatch: pytest.MonkeyPatch
) -> None:
    from fastapi.testclient import TestClient
    from tests.fixtures.seeding import seed_accounts

    from ozmimic.app import create_app

    credentials = seed_accounts(database_url)
    record_dialogs(database_url, simulated_dialogs(20, seed=5))
    assert runner_of(runtime).run(RetrainJob(trigger="test")).version_id == 2
    record_dialogs(database_url, simulated_dialogs(20, seed=6))
    assert runner_of(runtime).run(RetrainJob(trigger="test")).version_id == 3
    admin = {"Authorization": f"Bearer {credentials.admin_token}"}
    with TestClient(create_app(make_settings(database_url, scheduler=False))) as client:
        rolled = client.post("/api/v1/models/2/activate", headers=admin)
        assert rolled.status_code == 200, rolled.text
        assert client.get("/api/v1/models/active", headers=admin).json()["version"]["id"] == 2
        listed = {v["id"]: v for v in client.get("/api/v1/models", headers=admin).json()}
        assert listed[2]["active"] and not listed[3]["active"]
        assert listed[3]["trigger"] == "test" and listed[3]["gate"]["decision"] == "accepted"
    monkeypatch.setenv("OZMIMIC_DATABASE_URL", database_url)
    result = CliRunner().invoke(cli, ["model", "activate", "3"])
    assert result.exit_code == 0, result.output
    assert active_id(runtime) == 3


def test_retrain_that_raises_leaves_the_active_version_and_writes_nothing(
    runtime: Runtime,
) -> None:
    url = runtime.settings.database_url
    record_dialogs(url, simulated_dialogs(10, seed=7))
    assert runner_of(runtime).run(RetrainJob(trigger="test")).status == "activated"
    before = [v.id for v in versions(runtime)]
    # Every turn excluded in review: nothing to train a policy on, the job must give up.
    record_dialogs(url, simulated_dialogs(12, seed=8), excluded=True)
    outcome = runner_of(runtime).run(RetrainJob(trigger="test", horizon=12))
    assert outcome.status == "failed" and "labeled" in outcome.reason
    assert [v.id for v in versions(runtime)] == before
    assert active_id(runtime) == before[-1]


def test_only_one_retrain_runs_at_a_time(runtime: Runtime) -> None:
    record_dialogs(runtime.settings.database_url, simulated_dialogs(6, seed=9))
    holder = RetrainLock(runtime.engine)
    assert holder.acquire()
    try:
        outcome = runner_of(runtime).run(RetrainJob(trigger="test"))
        assert outcome.status == "skipped" and "another retrain" in outcome.reason
        assert [v.id for v in versions(runtime)] == [1]
    finally:
        holder.release()
    assert runner_of(runtime).run(RetrainJob(trigger="test")).status == "activated"


def test_min_new_dialogs_is_rechecked_under_the_lock(runtime: Runtime) -> None:
    record_dialogs(runtime.settings.database_url, simulated_dialogs(5, seed=10))
    job = RetrainJob(trigger="dialogs:5", min_new_dialogs=5)
    assert runner_of(runtime).run(job).status == "activated"
    # A second scheduler that saw the same five dialogs finds them already used.
    again = runner_of(runtime).run(job)
    assert again.status == "skipped" and "new ended dialogs" in again.reason
    assert len(versions(runtime)) == 2


def test_a_window_that_is_all_held_out_trains_on_it_without_a_gate(runtime: Runtime) -> None:
    url = runtime.settings.database_url
    record_dialogs(url, simulated_dialogs(3, seed=15), excluded=True)  # ids 1-3: no labels
    record_dialogs(url, simulated_dialogs(1, seed=16))  # id 4: held out (4 % 4 == 0)
    outcome = runner_of(runtime).run(RetrainJob(trigger="test", horizon=1))
    assert outcome.status == "activated", outcome.reason
    version = versions(runtime)[-1]
    assert version.data_window == [4] and version.metrics["n_held_out_dialogs"] == 0
    assert "no held-out teacher data" in version.gate["reason"]


def test_replicas_starting_together_seed_exactly_one_handcrafted_version(
    database_url: str,
) -> None:
    import threading

    runtime = build_runtime(make_settings(database_url))
    barrier = threading.Barrier(4)
    seeded: list[bool] = []

    def start_replica() -> None:
        barrier.wait()
        with runtime.sessionmaker.begin() as session:
            seeded.append(ensure_handcrafted_model(session, runtime.domain))

    threads = [threading.Thread(target=start_replica) for _ in range(4)]
    for thread in threads:
        thread.start()
    for thread in threads:
        thread.join()
    try:
        assert sorted(seeded) == [False, False, False, True]
        stored = versions(runtime)
        assert [v.source for v in stored] == ["handcrafted"]
        assert active_id(runtime) == stored[0].id
    finally:
        runtime.engine.dispose()
