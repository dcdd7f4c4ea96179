"""Export → import → export gives identical files; CSV, BIF, JSON exports; WoZ CSV import."""

from __future__ import annotations

import csv
import io
import json
from pathlib import Path

from fastapi.testclient import TestClient
from pgmpy.readwrite import BIFReader
from tests.fixtures.app import Api, make_settings
from tests.fixtures.database import fresh_database
from tests.fixtures.seeding import seed_accounts
from tests.integration.review_helpers import REVIEW, record_dialogs, researcher

from ozmimic.app import create_app
from ozmimic.belief import BeliefTracker, DialogModel, Evidence
from ozmimic.domain import load_domain


def _annotate(api: Api, dialog_id: int) -> None:
    reviewer = researcher(api)
    reviewer.put(f"{REVIEW}/dialogs/{dialog_id}/turns/2/label", json={"label": "ask_repeat"})
    reviewer.put(f"{REVIEW}/dialogs/{dialog_id}/turns/1/exclusion", json={"excluded": True})
    reviewer.post(f"{REVIEW}/dialogs/{dialog_id}/tags", json={"tag": "gt:interested"})
    reviewer.post(f"{REVIEW}/dialogs/{dialog_id}/notes", json={"body": "ünïcode ok", "turn": 2})


def test_jsonl_export_import_export_is_identical(api: Api, backend: str, tmp_path: Path) -> None:
    ids = record_dialogs(api, 3, metadata={"user_type": "interested", "nested": {"k": [1, 2]}})
    _annotate(api, ids[1])
    first = researcher(api).get(f"{REVIEW}/export/dialogs.jsonl")
    assert first.status_code == 200
    # Larger than the 64 KiB limit of JSON bodies: imports have their own limit.
    assert len(first.content) > 64 * 1024
    lines = first.text.splitlines()
    assert len(lines) == 3
    record = json.loads(lines[1])
    assert record["tags"][0]["tag"] == "gt:interested"
    assert [h["field"] for h in record["history"]] == ["label", "excluded", "tag_added"]
    assert record["turns"][0]["excluded"] is True and "id" not in record

    # This instance's own export, imported back: every dialog is already here.
    back = researcher(api).post(
        f"{REVIEW}/import/jsonl",
        files={"file": ("dialogs.jsonl", first.content, "application/x-ndjson")},
    )
    assert back.status_code == 200, back.text
    assert back.json()["dialogs"] == 0
    assert back.json()["skipped"] == [
        f"line {n}: this instance recorded it: dialog {i}" for n, i in enumerate(ids, start=1)
    ]

    with fresh_database(backend, tmp_path / "other") as other_url:
        other = seed_accounts(other_url)
        settings = make_settings(other_url)
        with TestClient(create_app(settings)) as client:
            headers = {"Authorization": f"Bearer {other.researcher_token}"}
            # Another instance already has a dialog, so the imported ids differ.
            record_dialogs(Api(client, other, other_url), 1)
            imported = client.post(
                f"{REVIEW}/import/jsonl",
                files={"file": ("dialogs.jsonl", first.content, "application/x-ndjson")},
                headers=headers,
            )
            assert imported.status_code == 200, imported.text
            result = imported.json()
            assert result["dialogs"] == 3 and result["dialog_ids"][0] != ids[0]
            again = client.get(
                f"{REVIEW}/export/dialogs.jsonl",
                params={"created_to": "2100-01-01T00:00:00+00:00"},
                headers=headers,
            )
            exported = again.text.splitlines()[1:]
            assert "\n".join(exported) + "\n" == first.text
            replay = client.get(f"{REVIEW}/dialogs/{result['dialog_ids'][1]}", headers=headers)
            assert replay.json()["tags"] == ["gt:interested"]
            assert replay.json()["turns"][1]["label"] == "ask_repeat"

            # The same file again (lines reordered): nothing is stored twice.
            reordered = "\n".join(reversed(first.text.splitlines())) + "\n"
            twice = client.post(
                f"{REVIEW}/import/jsonl",
                files={"file": ("dialogs.jsonl", reordered.encode(), "application/x-ndjson")},
                headers=headers,
            )
            assert twice.status_code == 200, twice.text
            assert twice.json()["dialogs"] == 0 and twice.json()["dialog_ids"] == []
            assert twice.json()["skipped"] == [
                f"line {n}: already imported as dialog {result['dialog_ids'][3 - n]}"
                for n in (1, 2, 3)
            ]
            after = client.get(
                f"{REVIEW}/export/dialogs.jsonl",
                params={"created_to": "2100-01-01T00:00:00+00:00"},
                headers=headers,
            )
            assert after.text == again.text


def test_turns_csv_has_one_row_per_turn_with_the_belief_flattened(api: Api) -> None:
    ids = record_dialogs(api, 2)
    body = researcher(api).get(f"{REVIEW}/export/turns.csv", params={"robot": "robot-1"})
    assert body.status_code == 200 and body.headers["content-type"].startswith("text/csv")
    rows = list(csv.DictReader(io.StringIO(body.text)))
    replays = [researcher(api).get(f"{REVIEW}/dialogs/{i}").json() for i in ids]
    turns = [(r["id"], t) for r in replays for t in r["turns"]]
    assert len(rows) == len(turns)
    assert "b.g_more=true" in rows[0] and "b.u_quest=offTopic" in rows[0]
    for row, (dialog_id, turn) in zip(rows, turns, strict=True):
        assert int(row["dialog_id"]) == dialog_id and int(row["turn"]) == turn["turn"]
        assert row["act"] == turn["act"] and row["label"] == turn["label"]
        assert row["user_act"] == turn["observation"]["user_act"]
        assert float(row["b.g_more=true"]) == turn["belief"]["g_more"]["true"]
        assert float(row["b.h_quest=onTopic"]) == turn["belief"]["h_quest"]["onTopic"]


def test_model_exports_as_bif_that_pgmpy_reads_and_as_json(api: Api) -> None:
    bif = researcher(api).get(f"{REVIEW}/export/models/active.bif")
    assert bif.status_code == 200
    network = BIFReader(string=bif.text).get_model()
    assert network.check_model()
    assert {"g_more", "u_quest", "o_att"} <= set(network.nodes())
    as_json = researcher(api).get(f"{REVIEW}/export/models/1.json").json()
    domain = load_domain("museum")
    assert DialogModel.from_dict(as_json["theta"], domain) == DialogModel.from_domain(domain)
    assert as_json["policy"] is None and as_json["model_version_id"] == 1
    assert researcher(api).get(f"{REVIEW}/export/models/77.json").status_code == 404


def test_woz_csv_import_filters_each_dialog_with_the_current_model(api: Api) -> None:
    text = (
        "dialog,turn,act,user_act,attention,o_more,o_quest,label\n"
        "s1,1,present,silence,true,,,\n"
        "s1,2,offer_more,affirm,0.8,,,\n"
        "s1,3,present,request_stop,false,,,end\n"
        "s1,4,end,,,,,\n"
        "s2,2,offer_questions,ask_on-topic,true,,,\n"
        "s2,1,present,silence,true,,,\n"
        "s2,3,respond_on-topic,silence,,,,\n"
        "s2,4,end,silence,true,,,\n"
    )
    response = researcher(api).post(
        f"{REVIEW}/import/woz-csv", files={"file": ("woz.csv", text.encode(), "text/csv")}
    )
    assert response.status_code == 200, response.text
    result = response.json()
    assert result["dialogs"] == 2 and result["turns"] == 8 and result["skipped"] == []
    tracker = BeliefTracker(DialogModel.from_domain(load_domain("museum")))
    script = {
        0: (
            ["present", "offer_more", "present", "end"],
            ["silence", "affirm", "request_stop", None],
        ),
        1: (
            ["present", "offer_questions", "respond_on-topic", "end"],
            ["silence", "ask_on-topic", "silence", "silence"],
        ),
    }
    attention = {0: [True, 0.8, False, None], 1: [True, True, None, True]}
    for index, dialog_id in enumerate(result["dialog_ids"]):
        replay = researcher(api).get(f"{REVIEW}/dialogs/{dialog_id}").json()
        acts, user_acts = script[index]
        evidence = [
            Evidence(user_act=u, attention=a)
            for u, a in zip(user_acts, attention[index], strict=True)
        ]
        expected = tracker.filter(acts, evidence)[1:]
        assert replay["status"] == "ended" and replay["mode"] == "wizard"
        assert [t["act"] for t in replay["turns"]] == acts
        for turn, posterior in zip(replay["turns"], expected, strict=True):
            for state, p in posterior.marginals["g_more"].items():
                assert abs(turn["belief"]["g_more"][state] - p) < 1e-9
    first = researcher(api).get(f"{REVIEW}/dialogs/{result['dialog_ids'][0]}").json()
    assert [t["label"] for t in first["turns"]] == ["present", "offer_more", "end", "end"]
    bad = researcher(api).post(
        f"{REVIEW}/import/woz-csv",
        files={"file": ("bad.csv", b"dialog,turn,act\nx,1,dance\n", "text/csv")},
    )
    assert bad.status_code == 422 and "dance" in bad.json()["message"]
    assert (
        api.wizard.post(
            f"{REVIEW}/import/woz-csv", files={"file": ("woz.csv", text.encode(), "text/csv")}
        ).status_code
        == 403
    )
