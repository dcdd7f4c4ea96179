"""The JSON columns' serializer: orjson's speed, the standard library's reach."""

from __future__ import annotations

import json

import numpy as np

from ozmimic.db.engine import json_dumps


def test_what_the_turn_loop_stores_reads_back_unchanged() -> None:
    value = {
        "belief": {"goal": {"more": 0.25, "done": 0.75}},
        "features": [0.1, 1e-300, -2.5],
        "suggestion": {"action": "present", "ranking": [["present", 0.9]]},
        "ok": True,
        "none": None,
    }
    assert json.loads(json_dumps(value)) == value


def test_keys_and_numpy_values_are_turned_into_json_as_json_dumps_would() -> None:
    assert json.loads(json_dumps({1: "a", 2.5: "b"})) == {"1": "a", "2.5": "b"}
    assert json.loads(json_dumps({"p": np.float64(0.5), "v": np.array([1.0, 2.0])})) == {
        "p": 0.5,
        "v": [1.0, 2.0],
    }


def test_what_orjson_refuses_is_still_stored_exactly() -> None:
    # Both came from the fuzzer in client metadata: an integer beyond 64 bits, a lone surrogate.
    value = {"big": 344833242307474376097792, "text": "\ud9d1x"}
    assert json.loads(json_dumps(value)) == value
    assert json.loads(json_dumps({"big": -(2**70)})) == {"big": -(2**70)}
