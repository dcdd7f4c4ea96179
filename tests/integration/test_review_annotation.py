"""Label history, exclusion (honoured by retraining), tags, notes and Cohen's kappa."""

from __future__ import annotations

from sklearn.metrics import cohen_kappa_score
from tests.fixtures.app import Api
from tests.integration.review_helpers import REVIEW, record_dialogs, researcher, retrain

from ozmimic.db import make_engine, make_sessionmaker
from ozmimic.dialogs.repository import DialogRepository
from ozmimic.retraining.window import labeled_dialogs

WIZARD = "wizard:wizard-token"
RESEARCHER = "researcher:researcher-token"
ADMIN = "admin:admin-token"


def test_relabelling_keeps_every_previous_value_with_who_and_when(api: Api) -> None:
    [dialog_id] = record_dialogs(api, 1)
    url = f"{REVIEW}/dialogs/{dialog_id}"
    original = researcher(api).get(url).json()["turns"][1]
    assert original["label_by"] == WIZARD
    wanted = "end" if original["label"] != "end" else "present"

    first = researcher(api).put(
        f"{url}/turns/2/label", json={"label": wanted, "reason": "visitor was leaving"}
    )
    assert first.status_code == 200, first.text
    assert first.json()["label"] == wanted and first.json()["label_by"] == RESEARCHER
    second = api.admin.put(f"{url}/turns/2/label", json={"label": "ask_repeat"})
    assert second.json()["label"] == "ask_repeat" and second.json()["changes"] == 2

    history = researcher(api).get(f"{url}/history", params={"turn": 2}).json()
    assert [(e["field"], e["old_value"], e["new_value"]) for e in history] == [
        ("label", original["label"], wanted),
        ("label", wanted, "ask_repeat"),
    ]
    assert [e["actor"] for e in history] == [RESEARCHER, ADMIN]
    assert history[0]["old_by"] == WIZARD and history[0]["old_at"] is not None
    assert history[0]["reason"] == "visitor was leaving"
    assert history[1]["old_by"] == RESEARCHER
    assert history[0]["at"] <= history[1]["at"]
    # The act that ran is recorded data, never touched by relabelling.
    replay = researcher(api).get(url).json()
    assert replay["turns"][1]["act"] == original["act"]
    assert replay["turns"][1]["changes"] == 2
    # Other turns have no history.
    assert researcher(api).get(f"{url}/history", params={"turn": 1}).json() == []


def test_unknown_label_is_rejected_and_writes_no_history(api: Api) -> None:
    [dialog_id] = record_dialogs(api, 1)
    url = f"{REVIEW}/dialogs/{dialog_id}"
    bad = researcher(api).put(f"{url}/turns/1/label", json={"label": "dance"})
    assert bad.status_code == 422 and bad.json()["field"] == "label"
    assert researcher(api).put(f"{url}/turns/99/label", json={"label": "end"}).status_code == 404
    assert researcher(api).get(f"{url}/history").json() == []


def test_excluded_turns_and_dialogs_are_left_out_of_training(api: Api) -> None:
    ids = record_dialogs(api, 4)
    reviewer = researcher(api)
    turn = reviewer.put(
        f"{REVIEW}/dialogs/{ids[0]}/turns/1/exclusion", json={"excluded": True, "reason": "noise"}
    )
    assert turn.status_code == 200 and turn.json()["excluded"] is True
    dialog = reviewer.put(f"{REVIEW}/dialogs/{ids[1]}/exclusion", json={"excluded": True})
    assert dialog.status_code == 200 and dialog.json()["excluded"] is True

    # What the retrain job reads: the excluded dialog is gone, the excluded turn is flagged.
    engine = make_engine(api.database_url)
    try:
        with make_sessionmaker(engine)() as session:
            repository = DialogRepository(session)
            window = repository.last_ended(100)
            assert [d.id for d in window] == [ids[0], ids[2], ids[3]]
            data = labeled_dialogs(window, repository.turns_of([d.id for d in window]))
            assert data[0].excluded[0] is True and not any(data[0].excluded[1:])
    finally:
        engine.dispose()
    assert retrain(api)["version"]["n_dialogs"] == 3

    history = reviewer.get(f"{REVIEW}/dialogs/{ids[1]}/history").json()
    assert [(e["field"], e["old_value"], e["new_value"]) for e in history] == [
        ("dialog_excluded", False, True)
    ]
    browse = reviewer.get(f"{REVIEW}/dialogs", params={"excluded": True}).json()["items"]
    assert [row["id"] for row in browse] == [ids[1]]


def test_tags_and_notes_are_recorded_with_their_author(api: Api) -> None:
    [dialog_id] = record_dialogs(api, 1)
    url = f"{REVIEW}/dialogs/{dialog_id}"
    reviewer = researcher(api)
    reviewer.post(f"{url}/tags", json={"tag": "user:chatter"})
    assert reviewer.post(f"{url}/tags", json={"tag": "gt:chatter"}).json() == [
        "gt:chatter",
        "user:chatter",
    ]
    assert reviewer.delete(f"{url}/tags/user:chatter").json() == ["gt:chatter"]
    assert reviewer.delete(f"{url}/tags/user:chatter").status_code == 404
    note = reviewer.post(f"{url}/notes", json={"body": "asked twice", "turn": 2})
    assert note.status_code == 201 and note.json()["author"] == RESEARCHER
    assert reviewer.post(f"{url}/notes", json={"body": "x", "turn": 99}).status_code == 404
    replay = reviewer.get(url).json()
    assert replay["tags"] == ["gt:chatter"]
    assert [(n["turn"], n["body"]) for n in replay["notes"]] == [(2, "asked twice")]
    fields = [
        (e["field"], e["old_value"], e["new_value"]) for e in reviewer.get(f"{url}/history").json()
    ]
    assert fields == [
        ("tag_added", None, "user:chatter"),
        ("tag_added", None, "gt:chatter"),
        ("tag_removed", "user:chatter", None),
    ]
    assert reviewer.get(f"{REVIEW}/tags").json() == [{"tag": "gt:chatter", "dialogs": 1}]


def test_kappa_of_wizard_and_researcher_matches_sklearn(api: Api) -> None:
    ids = record_dialogs(api, 3)
    reviewer = researcher(api)
    acts = ["present", "offer_more", "end", "offer_questions"]
    wizard_labels, researcher_labels = [], []
    step = 0
    for dialog_id in ids:
        for turn in reviewer.get(f"{REVIEW}/dialogs/{dialog_id}").json()["turns"]:
            step += 1
            # Agree on two turns in three, otherwise pick a different act.
            mine = turn["label"] if step % 3 else acts[step % len(acts)]
            wizard_labels.append(turn["label"])
            researcher_labels.append(mine)
            response = reviewer.put(
                f"{REVIEW}/dialogs/{dialog_id}/turns/{turn['turn']}/label", json={"label": mine}
            )
            assert response.status_code == 200
    # The researcher changes one mind: only the latest label counts.
    reviewer.put(f"{REVIEW}/dialogs/{ids[0]}/turns/1/label", json={"label": "ask_repeat"})
    researcher_labels[0] = "ask_repeat"

    agreement = reviewer.get(
        f"{REVIEW}/agreement", params={"reviewer_a": WIZARD, "reviewer_b": RESEARCHER}
    ).json()
    assert agreement["n_turns"] == len(wizard_labels)
    expected = cohen_kappa_score(wizard_labels, researcher_labels)
    assert abs(agreement["kappa"] - expected) < 1e-12
    observed = sum(a == b for a, b in zip(wizard_labels, researcher_labels, strict=True))
    assert abs(agreement["observed_agreement"] - observed / len(wizard_labels)) < 1e-12
    assert sum(map(sum, agreement["confusion_matrix"])) == len(wizard_labels)
    reviewers = {r["reviewer"] for r in reviewer.get(f"{REVIEW}/reviewers").json()}
    assert reviewers == {RESEARCHER}
    same = reviewer.get(f"{REVIEW}/agreement", params={"reviewer_a": WIZARD, "reviewer_b": WIZARD})
    assert same.status_code == 409


def test_labels_changed_through_the_turn_loop_api_appear_in_the_history(api: Api) -> None:
    [dialog_id] = record_dialogs(api, 1)
    before = researcher(api).get(f"{REVIEW}/dialogs/{dialog_id}").json()["turns"][0]
    changed = api.wizard.put(
        f"/api/v1/dialogs/{dialog_id}/turns/1/label",
        json={"label": "end", "reason": "too long", "excluded": True},
    )
    assert changed.status_code == 200, changed.text
    history = researcher(api).get(f"{REVIEW}/dialogs/{dialog_id}/history", params={"turn": 1})
    assert [(e["field"], e["old_value"], e["new_value"], e["actor"]) for e in history.json()] == [
        ("label", before["label"], "end", WIZARD),
        ("excluded", False, True, WIZARD),
    ]
    assert history.json()[0]["old_by"] == WIZARD and history.json()[0]["reason"] == "too long"
