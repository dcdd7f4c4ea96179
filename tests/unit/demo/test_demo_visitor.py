"""The demo visitor through a real server: a simulated robot + visitor run a whole dialog."""

from __future__ import annotations

import time
import uuid
from collections.abc import Iterator

import httpx
import pytest
from tests.e2e.demo_server import DemoServer, demo_server

from ozmimic.belief import Evidence
from ozmimic.demo.service import observation_body

# A real server with demo robots for the module.
pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def server(tmp_path_factory: pytest.TempPathFactory) -> Iterator[DemoServer]:
    """One real server for the module: every test starts its own demo robots on it."""
    with demo_server(tmp_path_factory.mktemp("demo")) as running:
        yield running


def _as(server: DemoServer, token: str) -> httpx.Client:
    return httpx.Client(
        base_url=server.url, headers={"Authorization": f"Bearer {token}"}, timeout=30
    )


def test_observation_body_turns_an_nbest_dict_into_the_contract_list() -> None:
    body = observation_body(3, Evidence(user_act={"affirm": 0.7, "negate": 0.3}, attention=0.8))
    assert body == {
        "turn": 3,
        "user_act": [{"act": "affirm", "p": 0.7}, {"act": "negate", "p": 0.3}],
        "attention": 0.8,
        # What the recogniser heard best, as the console shows it (never evidence).
        "transcript": "Yes, please.",
    }
    # Silence is heard as nothing: no transcript.
    assert observation_body(1, Evidence(user_act="silence")) == {"turn": 1, "user_act": "silence"}
    assert observation_body(2, Evidence()) == {"turn": 2}


def _decide(client: httpx.Client, dialog_id: int, turn: int, action: str) -> None:
    response = client.post(
        f"/api/v1/dialogs/{dialog_id}/decisions",
        json={"turn": turn, "action": action},
        headers={"Idempotency-Key": str(uuid.uuid4())},
    )
    assert response.status_code == 200, response.text


def _start(client: httpx.Client, **body: object) -> dict[str, object]:
    """Start a demo and wait until its robot has opened the dialog."""
    started = client.post("/api/v1/demo/visitors", json=body)
    assert started.status_code == 202, started.text
    demo_id = started.json()["id"]
    deadline = time.monotonic() + 15
    while time.monotonic() < deadline:
        demo = client.get(f"/api/v1/demo/visitors/{demo_id}").json()
        if demo["dialog_id"] is not None or demo["status"] == "failed":
            return demo  # type: ignore[no-any-return]
        time.sleep(0.05)
    raise AssertionError("the demo robot did not open its dialog")


def _wait_for_turn(client: httpx.Client, dialog_id: int, turn: int) -> dict[str, object]:
    deadline = time.monotonic() + 15
    while time.monotonic() < deadline:
        detail = client.get(f"/api/v1/dialogs/{dialog_id}").json()
        if detail["turn"] >= turn or detail["status"] == "ended":
            return detail  # type: ignore[no-any-return]
        time.sleep(0.05)
    raise AssertionError(f"dialog {dialog_id} did not reach turn {turn}")


@pytest.mark.parametrize("user_type", ["interested", "mixture"])
def test_a_demo_visitor_answers_every_executed_act_until_the_end(
    server: DemoServer, user_type: str
) -> None:
    wizard = _as(server, server.credentials.wizard_token)
    demo = _start(wizard, user_type=user_type, pace_seconds=0, seed=7)
    assert demo["user_type"] == user_type and demo["status"] == "running", demo
    dialog_id = demo["dialog_id"]

    for turn, act in enumerate(["present", "offer_more", "present", "end"], start=1):
        _decide(wizard, dialog_id, turn, act)
        detail = _wait_for_turn(wizard, dialog_id, turn + 1)
    assert detail["status"] == "ended"
    turns = detail["turns"]
    assert [t["act"] for t in turns] == ["present", "offer_more", "present", "end"]
    # Every executed act got an observation from the simulated visitor's recogniser.
    assert all(t["observation"] and "user_act" in t["observation"] for t in turns)
    assert detail["robot"] == demo["robot"] and detail["metadata"]["user_type"] == user_type

    deadline = time.monotonic() + 10
    while time.monotonic() < deadline:
        finished = wizard.get(f"/api/v1/demo/visitors/{demo['id']}").json()
        if finished["status"] == "finished":
            break
        time.sleep(0.05)
    assert finished["status"] == "finished" and finished["turns"] == 4
    assert demo["id"] in [d["id"] for d in wizard.get("/api/v1/demo/visitors").json()]
    # The demo's robot token dies with it.
    admin = _as(server, server.credentials.admin_token)
    tokens = [t for t in admin.get("/api/v1/tokens").json() if t["robot"] == demo["robot"]]
    assert len(tokens) == 1 and tokens[0]["revoked_at"] is not None


def test_a_robot_token_cannot_start_a_demo(server: DemoServer) -> None:
    response = httpx.post(
        f"{server.url}/api/v1/demo/visitors",
        json={"user_type": "passive"},
        headers={"Authorization": f"Bearer {server.credentials.robot_token}"},
    )
    assert response.status_code == 403
    unknown = httpx.post(
        f"{server.url}/api/v1/demo/visitors",
        json={"user_type": "grumpy"},
        headers={"Authorization": f"Bearer {server.credentials.wizard_token}"},
    )
    assert unknown.status_code == 422 and "user_type" in unknown.text


def test_seeded_demo_visitors_behave_the_same(server: DemoServer) -> None:
    """Same seed, same acts → same observations (the demo is reproducible for a tutorial)."""
    observations = []
    for _ in range(2):
        wizard = _as(server, server.credentials.wizard_token)
        demo = _start(wizard, user_type="chatter", pace_seconds=0, seed=11)
        for turn, act in enumerate(["present", "offer_questions"], start=1):
            _decide(wizard, demo["dialog_id"], turn, act)
            detail = _wait_for_turn(wizard, demo["dialog_id"], turn + 1)
        observations.append([t["observation"] for t in detail["turns"][:2]])
    assert observations[0] == observations[1]
    assert all(o is not None for o in observations[0])


def test_running_demo_visitors_are_bounded_and_a_stopped_one_frees_its_place(
    server: DemoServer, monkeypatch: pytest.MonkeyPatch
) -> None:
    from ozmimic.demo import service as demo_service

    with _as(server, server.credentials.admin_token) as client:
        running = [
            d
            for d in client.get("/api/v1/demo/visitors").json()
            if d["status"] in ("starting", "running")
        ]
        # The server runs in this process: lower its bound to what runs now, plus one.
        monkeypatch.setattr(demo_service, "MAX_RUNNING_VISITORS", len(running) + 1)
        first = _start(client, user_type="passive", mode="wizard")
        refused = client.post("/api/v1/demo/visitors", json={"user_type": "chatter"})
        assert refused.status_code == 409, refused.text
        assert "demo visitors are already running" in refused.json()["message"]
        stopped = client.delete(f"/api/v1/demo/visitors/{first['id']}")
        assert stopped.status_code == 200
        deadline = time.monotonic() + 30
        while time.monotonic() < deadline:
            status = client.get(f"/api/v1/demo/visitors/{first['id']}").json()["status"]
            if status not in ("starting", "running"):
                break
            time.sleep(0.05)
        again = client.post("/api/v1/demo/visitors", json={"user_type": "chatter"})
        assert again.status_code == 202, again.text
        client.delete(f"/api/v1/demo/visitors/{again.json()['id']}")


def test_a_teaching_visitor_is_sampled_from_theta_and_its_dialog_is_tagged(
    server: DemoServer,
) -> None:
    """Teaching mode (paper, section 4 step 3): θ's own visitor answers with the model's
    observation variables, and the dialog says it is a teaching dialog."""
    wizard = _as(server, server.credentials.wizard_token)
    demo = _start(wizard, user_type="model", pace_seconds=0, seed=5)
    assert demo["user_type"] == "model" and demo["status"] == "running", demo
    acts = ["present", "offer_questions", "present", "end"]
    for turn, act in enumerate(acts, start=1):
        _decide(wizard, demo["dialog_id"], turn, act)
        detail = _wait_for_turn(wizard, demo["dialog_id"], turn + 1)
    assert detail["status"] == "ended"
    assert detail["metadata"] == {"demo": True, "user_type": "model", "teaching": True}
    for turn in detail["turns"]:
        observation = turn["observation"]
        # θ's observation variables, drawn as hard values, not a recogniser's n-best list
        assert set(observation) == {"o_more", "o_quest", "attention"}, observation
        assert isinstance(observation["attention"], bool)
