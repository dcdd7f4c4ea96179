"""Counterfactual suggestions and the dashboard's figures, against scikit-learn and the
science packages computed independently in the test."""

from __future__ import annotations

from collections.abc import Iterator
from typing import Any

import numpy as np
import pytest
from fastapi.testclient import TestClient
from sklearn.metrics import confusion_matrix, precision_recall_fscore_support
from tests.fixtures.app import Api, make_settings
from tests.fixtures.database import BACKENDS, fresh_database
from tests.fixtures.seeding import seed_accounts
from tests.integration.review_helpers import REVIEW, record_dialogs, refiltered, researcher, retrain

from ozmimic.app import create_app
from ozmimic.belief import DialogModel
from ozmimic.domain import load_domain
from ozmimic.policy import ImitationPolicy, get_teacher


@pytest.fixture(scope="module", params=BACKENDS)
def trained(
    request: pytest.FixtureRequest, tmp_path_factory: pytest.TempPathFactory
) -> Iterator[tuple[Api, list[int], dict[str, Any]]]:
    """Four wizard dialogs and version 2 retrained on them (θ by EM and a policy), shared
    by the module's tests (retraining takes seconds); the tests only add to it."""
    with fresh_database(str(request.param), tmp_path_factory.mktemp("review-metrics")) as url:
        credentials = seed_accounts(url)
        with TestClient(create_app(make_settings(url))) as client:
            api = Api(client, credentials, url)
            ids = record_dialogs(api, 4)
            version = retrain(api)["version"]
            assert version["id"] == 2 and version["has_policy"]
            yield api, ids, api.admin.get("/api/v1/models/2/export").json()


def _ended(api: Api) -> list[int]:
    rows = researcher(api).get(f"{REVIEW}/dialogs", params={"status": "ended"}).json()["items"]
    return sorted(row["id"] for row in rows)


def _labeled_examples(
    api: Api, ids: list[int], theta: dict[str, Any]
) -> tuple[list[np.ndarray], list[str]]:
    features, labels = [], []
    for dialog_id in ids:
        turns = researcher(api).get(f"{REVIEW}/dialogs/{dialog_id}").json()["turns"]
        posteriors = refiltered(theta, turns)
        for turn, before in zip(turns, posteriors, strict=False):
            if turn["label"] is not None and not turn["excluded"]:
                features.append(before.features)
                labels.append(turn["label"])
    return features, labels


def _assert_equals_sklearn(
    api: Api, metrics: dict[str, Any], unseen: list[int], export: dict[str, Any]
) -> None:
    """A Table 3 is scikit-learn's on the labeled turns of `unseen`, re-filtered under the
    version's θ, and its reliability bins add up to the same turns."""
    features, truth = _labeled_examples(api, unseen, export["theta"])
    policy = ImitationPolicy.from_dict(export["policy"])
    predicted = list(policy.predict(np.vstack(features)))
    labels = metrics["labels"]
    assert set(labels) == set(truth) | set(predicted)
    assert metrics["n_turns"] == len(truth) and metrics["n_dialogs"] == len(unseen)
    precision, recall, _, support = precision_recall_fscore_support(
        truth, predicted, labels=labels, zero_division=0
    )
    for i, act in enumerate(labels):
        assert metrics["per_act"][act]["precision"] == pytest.approx(precision[i], abs=1e-12)
        assert metrics["per_act"][act]["recall"] == pytest.approx(recall[i], abs=1e-12)
        assert metrics["per_act"][act]["support"] == support[i]
    assert metrics["confusion_matrix"] == confusion_matrix(truth, predicted, labels=labels).tolist()
    assert metrics["accuracy"] == pytest.approx(np.mean(np.array(truth) == np.array(predicted)))
    # The reliability curve: the top suggestion's confidence against how often it is right.
    proba = policy.predict_proba(np.vstack(features))
    confidence, right = proba.max(axis=1), np.array(predicted) == np.array(truth)
    calibration = metrics["calibration"]
    assert calibration["turns"] == len(truth)
    assert sum(b["turns"] for b in calibration["bins"]) == len(truth)
    expected = sum(
        b["turns"] / len(truth) * abs(b["accuracy"] - b["confidence"]) for b in calibration["bins"]
    )
    assert calibration["ece"] == pytest.approx(expected)
    overall = sum(b["turns"] * b["confidence"] for b in calibration["bins"]) / len(truth)
    assert overall == pytest.approx(confidence.mean()) and right.mean() == pytest.approx(
        sum(b["turns"] * b["accuracy"] for b in calibration["bins"]) / len(truth)
    )


def test_counterfactual_of_a_scripted_teacher_follows_its_rules_on_refiltered_beliefs(
    trained: tuple[Api, list[int], dict[str, Any]],
) -> None:
    api, ids, _ = trained
    body = researcher(api).get(
        f"{REVIEW}/dialogs/{ids[0]}/counterfactual", params={"teacher": "strict", "version": 1}
    )
    assert body.status_code == 200, body.text
    result = body.json()
    turns = researcher(api).get(f"{REVIEW}/dialogs/{ids[0]}").json()["turns"]
    theta = api.admin.get("/api/v1/models/1/export").json()["theta"]
    posteriors = refiltered(theta, turns)
    teacher = get_teacher("strict")
    assert result["source"] == "teacher:strict" and len(result["turns"]) == len(turns)
    for row, turn, before in zip(result["turns"], turns, posteriors, strict=False):
        assert row["recorded_act"] == turn["act"]
        assert row["action"] == teacher.decide(before, before.act)
    # Under the θ the dialog ran with, b_{t-1} is the belief recorded at turn t-1.
    for row, previous in zip(result["turns"][1:], turns, strict=False):
        for variable in ("g_more", "g_quest", "u_more"):
            for state, p in previous["belief"][variable].items():
                assert abs(row["belief"][variable][state] - p) < 1e-9


def test_counterfactual_of_a_model_version_ranks_with_its_policy_on_its_theta(
    trained: tuple[Api, list[int], dict[str, Any]],
) -> None:
    api, ids, export = trained
    result = (
        researcher(api)
        .get(f"{REVIEW}/dialogs/{ids[1]}/counterfactual", params={"version": 2})
        .json()
    )
    assert result["source"] == "model:2"
    policy = ImitationPolicy.from_dict(export["policy"])
    turns = researcher(api).get(f"{REVIEW}/dialogs/{ids[1]}").json()["turns"]
    for row, before in zip(result["turns"], refiltered(export["theta"], turns), strict=False):
        ranked = policy.rank(before.features, k=3)
        assert row["action"] == ranked[0][0]
        assert abs(row["confidence"] - ranked[0][1]) < 1e-9
        assert [r["action"] for r in row["ranking"]] == [a for a, _ in ranked]
    # Version 1 has no policy: asking for its suggestions is a conflict, not an invention.
    no_policy = researcher(api).get(
        f"{REVIEW}/dialogs/{ids[1]}/counterfactual", params={"version": 1}
    )
    assert no_policy.status_code == 409
    unknown = researcher(api).get(
        f"{REVIEW}/dialogs/{ids[1]}/counterfactual", params={"teacher": "lazy"}
    )
    assert unknown.status_code == 422 and unknown.json()["field"] == "teacher"


def test_parameter_history_lists_every_learnable_entry_of_every_version(
    trained: tuple[Api, list[int], dict[str, Any]],
) -> None:
    api, _, export = trained
    history = (
        researcher(api).get(f"{REVIEW}/metrics/parameters", params={"variable": ["g_more"]}).json()
    )
    assert history["versions"] == [1, 2]
    domain = load_domain("museum")
    [cpd] = [
        c
        for c in DialogModel.from_dict(export["theta"], domain).tabular_cpds()
        if c["variable"] == "g_more"
    ]
    values = np.asarray(cpd["values"]).ravel()
    assert len(history["series"]) == values.size
    assert {s["variable"] for s in history["series"]} == {"g_more"}
    got = np.asarray([s["values"][1] for s in history["series"]])
    assert np.allclose(got, values, atol=1e-12)
    handcrafted = DialogModel.from_domain(domain).tabular_cpds()
    [cpd0] = [c for c in handcrafted if c["variable"] == "g_more"]
    assert np.allclose([s["values"][0] for s in history["series"]], np.ravel(cpd0["values"]))
    named = {s["name"] for s in history["series"]}
    assert any(name.startswith("P(g_more=true | ") for name in named)


def test_accuracy_on_subsets_and_intervention_rate(
    trained: tuple[Api, list[int], dict[str, Any]],
) -> None:
    api, ids, export = trained
    reviewer = researcher(api)
    for dialog_id in ids[:3]:
        reviewer.post(f"{REVIEW}/dialogs/{dialog_id}/tags", json={"tag": "gt:a"})
    reviewer.post(f"{REVIEW}/dialogs/{ids[3]}/tags", json={"tag": "gt:b"})
    body = reviewer.get(f"{REVIEW}/metrics/accuracy", params={"subset": ["gt:a", "gt:b"]})
    assert body.status_code == 200, body.text
    result = body.json()
    assert result["versions"] == [2]
    policy = ImitationPolicy.from_dict(export["policy"])
    for subset, members in (("gt:a", ids[:3]), ("gt:b", ids[3:4])):
        features, truth = _labeled_examples(api, members, export["theta"])
        expected = float(np.mean(policy.predict(np.vstack(features)) == np.array(truth)))
        [row] = [s for s in result["subsets"] if s["subset"] == subset]
        assert row["n_dialogs"] == len(members)
        assert row["accuracy"][0] == pytest.approx(expected)

    # Now a dialog with suggestions (version 2 is active): the wizard overrides some.
    [later] = record_dialogs(api, 1)
    turns = reviewer.get(f"{REVIEW}/dialogs/{later}").json()["turns"]
    suggested = [t for t in turns if t["suggestion"] is not None]
    overrides = [t for t in suggested if t["label"] != t["suggestion"]["action"]]
    assert suggested
    points = reviewer.get(f"{REVIEW}/metrics/interventions", params={"bucket": 4}).json()["points"]
    assert [p["last_dialog_id"] for p in points] == [ids[3], later]
    assert points[0]["suggested_turns"] == 0 and points[0]["rate"] is None
    assert points[-1]["suggested_turns"] == len(suggested)
    assert points[-1]["overrides"] == len(overrides)


# Last: it adds dialogs to the module's shared database.
def test_version_metrics_equal_sklearn_on_the_dialogs_it_was_not_trained_on(
    trained: tuple[Api, list[int], dict[str, Any]],
) -> None:
    api, ids, export = trained
    later = record_dialogs(api, 3)  # dialogs that ran after version 2
    # A reviewer's correction must show up in the figures.
    researcher(api).put(f"{REVIEW}/dialogs/{later[0]}/turns/1/label", json={"label": "ask_repeat"})
    body = researcher(api).get(f"{REVIEW}/metrics/versions/2")
    assert body.status_code == 200, body.text
    metrics = body.json()
    trained_on = set(metrics["stored"]["train_dialog_ids"])
    assert set(ids) <= trained_on and not trained_on & set(later)
    unseen = [i for i in _ended(api) if i not in trained_on]
    assert metrics["left_out_trained"] == len(_ended(api)) - len(unseen)
    assert f"{len(unseen)} dialogs version 2 was not trained on" in metrics["evaluated_on"]
    _assert_equals_sklearn(api, metrics, unseen, export)
    assert "cv" in metrics["stored"]
    assert researcher(api).get(f"{REVIEW}/metrics/versions/1").status_code == 409


# After the Table 3 test: it retrains again and adds dialogs to the shared database.
def test_two_versions_are_compared_on_the_same_dialogs_neither_trained_on(
    trained: tuple[Api, list[int], dict[str, Any]],
) -> None:
    api, _, export_2 = trained
    version_3 = retrain(api)["version"]
    assert version_3["id"] == 3 and version_3["has_policy"]
    export_3 = api.admin.get("/api/v1/models/3/export").json()
    after_both = record_dialogs(api, 2)
    body = researcher(api).get(f"{REVIEW}/metrics/compare", params={"a": 2, "b": 3})
    assert body.status_code == 200, body.text
    result = body.json()
    a, b = result["a"], result["b"]
    assert (a["model_version_id"], b["model_version_id"]) == (2, 3)
    trained_2 = set(a["stored"]["train_dialog_ids"])
    trained_3 = set(b["stored"]["train_dialog_ids"])
    assert trained_2 and trained_3 and trained_2 != trained_3
    unseen = [i for i in _ended(api) if i not in trained_2 | trained_3]
    assert set(after_both) <= set(unseen)
    # Exactly the same dialogs for both, none of which either version trained on.
    assert sorted(result["dialog_ids"]) == unseen
    assert a["dialog_ids"] == b["dialog_ids"] == result["dialog_ids"]
    assert a["n_dialogs"] == b["n_dialogs"] == len(unseen)
    assert a["left_out_trained"] == b["left_out_trained"] == len(_ended(api)) - len(unseen)
    assert a["left_out_teaching"] == 0
    sentence = f"{len(unseen)} dialogs neither version 2 nor version 3 was trained on"
    assert sentence in result["evaluated_on"] and a["evaluated_on"] == result["evaluated_on"]
    assert a["n_turns"] == b["n_turns"]
    _assert_equals_sklearn(api, a, unseen, export_2)
    _assert_equals_sklearn(api, b, unseen, export_3)
    # The single-version Table 3 of version 3 scores more dialogs: those only 2 trained on.
    alone = researcher(api).get(f"{REVIEW}/metrics/versions/3").json()
    assert set(result["dialog_ids"]) <= set(alone["dialog_ids"])
    assert not set(alone["dialog_ids"]) & trained_3

    missing = researcher(api).get(f"{REVIEW}/metrics/compare", params={"a": 2, "b": 999})
    assert missing.status_code == 404 and missing.json()["field"] == "b"
    no_policy = researcher(api).get(f"{REVIEW}/metrics/compare", params={"a": 1, "b": 3})
    assert no_policy.status_code == 409 and no_policy.json()["field"] == "a"
