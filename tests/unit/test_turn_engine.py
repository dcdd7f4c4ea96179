"""The turn engine and the observation codec on plain data: no database, no server."""

from __future__ import annotations

import ast
import dataclasses
import random
import typing
from dataclasses import dataclass, replace
from datetime import UTC, datetime, timedelta
from pathlib import Path
from typing import Any

import pytest
from pydantic import BaseModel

from ozmimic.belief import BeliefTracker, DialogModel, Evidence
from ozmimic.bus.events import EVENT_TYPES
from ozmimic.dialogs import codec, engine
from ozmimic.dialogs.engine import (
    ActDecided,
    Actor,
    DialogEnded,
    DialogState,
    Observed,
    Provenance,
    SuggestionShown,
    Wake,
)
from ozmimic.domain import Domain, load_domain
from ozmimic.errors import Conflict, InvalidInput
from ozmimic.events.schemas import LiveEventOut, TruncatedPayload

PACKAGE = Path(__file__).resolve().parents[2] / "backend" / "ozmimic"
NOW = datetime(2025, 1, 2, 3, 4, 5, tzinfo=UTC)


@dataclass(frozen=True)
class FakeModel:
    """A model version: the hand-crafted θ, and a policy that always suggests ``act``."""

    tracker: BeliefTracker
    act: str | None = None
    version_id: int = 7
    dagger_beta: float | None = None

    @property
    def policy(self) -> object | None:
        return None if self.act is None else object()

    def suggest(self, features: Any, k: int = 3) -> dict[str, Any] | None:
        if self.act is None:
            return None
        return {"action": self.act, "confidence": 0.9, "ranking": [{"action": self.act, "p": 0.9}]}


@pytest.fixture(scope="module")
def museum() -> Domain:
    return load_domain("museum")


@pytest.fixture(scope="module")
def tracker(museum: Domain) -> BeliefTracker:
    return BeliefTracker(DialogModel.from_domain(museum))


def _open(museum: Domain, model: FakeModel, mode: str, **kwargs: Any) -> engine.DialogOpening:
    values: dict[str, Any] = {"beta": None, "exhibit": None, "metadata": {}, "seed": 11}
    values.update(kwargs)
    return engine.open_dialog(
        robot="r1", mode=mode, created_by="wizard:w", model=model, domain=museum, now=NOW, **values
    )


def _stored(opening: engine.DialogOpening, dialog_id: int = 3) -> DialogState:
    """The dialog as the repository would read it back."""
    return replace(opening.dialog, id=dialog_id)


# ---- opening ---------------------------------------------------------------------------------
def test_a_wizard_dialog_waits_for_the_wizard_and_announces_only_the_suggestion(
    museum: Domain, tracker: BeliefTracker
) -> None:
    opening = _open(museum, FakeModel(tracker, act="present"), "wizard", beta=0.3)
    assert opening.row["beta"] == opening.dialog.beta == 1.0
    assert opening.row["status"] == "open" and opening.row["current_turn"] == 1
    first = opening.first
    assert first.plan == engine.TurnPlan(Actor.WIZARD)
    assert first.row["teacher_turn"] is True and first.turn.act is None
    assert first.effects == (SuggestionShown(1, first.turn.suggestion, True, False),)


def test_beta_is_given_else_the_retrains_for_dagger_else_the_default(
    museum: Domain, tracker: BeliefTracker
) -> None:
    assert _open(museum, FakeModel(tracker), "dagger").dialog.beta == 0.5
    retrained = FakeModel(tracker, dagger_beta=0.8)
    assert _open(museum, retrained, "dagger").dialog.beta == 0.8
    assert _open(museum, retrained, "dagger", beta=0.2).dialog.beta == 0.2


def test_autonomous_needs_a_policy(museum: Domain, tracker: BeliefTracker) -> None:
    with pytest.raises(Conflict, match="no trained policy"):
        _open(museum, FakeModel(tracker), "autonomous")


def test_an_autonomous_turn_is_decided_by_the_policy_at_once(
    museum: Domain, tracker: BeliefTracker
) -> None:
    first = _open(museum, FakeModel(tracker, act="present"), "autonomous").first
    assert first.plan == engine.TurnPlan(Actor.POLICY, Provenance.POLICY)
    assert first.turn.act == "present" and first.turn.source == "policy"
    assert first.row["decided_by"] == "policy:v7" and first.row["confidence"] == 0.9
    shown, wake, decided = first.effects
    assert shown == SuggestionShown(1, first.turn.suggestion, False, True)
    assert wake == Wake(first.turn)
    assert isinstance(decided, ActDecided) and decided.executed and decided.action == "present"


# ---- who acts --------------------------------------------------------------------------------
def test_the_dagger_coin_is_drawn_from_seed_and_turn_and_stored(
    museum: Domain, tracker: BeliefTracker
) -> None:
    suggestion = {"action": "present", "confidence": 0.9}
    for beta in (0.0, 0.5, 1.0):
        dialog = DialogState(1, "r1", "dagger", beta, "open", 1, seed=42)
        for number in range(1, 30):
            plan = engine.who_acts(dialog, number, suggestion)
            coin = random.Random(f"42:{number}").random()
            assert plan.beta_coin == coin
            if coin < beta:
                assert plan == engine.TurnPlan(Actor.WIZARD, beta_coin=coin)
            else:
                assert plan == engine.TurnPlan(Actor.POLICY, Provenance.BETA_COIN, coin)
    # No policy yet: π = π*, and the coin is still stored.
    plan = engine.who_acts(DialogState(1, "r1", "dagger", 0.0, "open", 1, 42), 3, None)
    assert plan.actor is Actor.WIZARD and plan.beta_coin == random.Random("42:3").random()


def test_autonomous_falls_back_to_the_wizard_without_a_suggestion() -> None:
    dialog = DialogState(1, "r1", "autonomous", 0.0, "open", 1, 5)
    assert engine.who_acts(dialog, 1, None) == engine.TurnPlan(Actor.WIZARD)


# ---- observing -------------------------------------------------------------------------------
def _decided(museum: Domain, tracker: BeliefTracker, act: str) -> tuple[Any, Any, FakeModel]:
    model = FakeModel(tracker)
    opening = _open(museum, model, "wizard")
    dialog = _stored(opening)
    turn = replace(opening.first.turn, id=9)
    step = engine.apply_decision(dialog, turn, 1, act, None, "wizard:w", museum, NOW)
    return dialog, step.turn, model


def test_an_empty_observation_is_an_observation_of_nothing(
    museum: Domain, tracker: BeliefTracker
) -> None:
    dialog, turn, model = _decided(museum, tracker, "present")
    stored = codec.stored_of_wire({"turn": 1})
    assert stored == {} and codec.evidence_of(stored).is_empty
    step = engine.apply_observation(
        dialog, turn, 1, stored, codec.evidence_of(stored), model, museum, NOW
    )
    assert step.turn_id == 9 and step.turn_values["observation"] == {}
    assert step.dialog_values["current_turn"] == 2 and not step.done
    assert step.next is not None and step.next.turn.turn == 2
    assert step.effects[0] == Observed(1, {}, step.belief, False)
    assert isinstance(step.effects[1], SuggestionShown) and step.effects[1].turn == 2


def test_the_end_act_ends_the_dialog_and_wakes_the_polls(
    museum: Domain, tracker: BeliefTracker
) -> None:
    dialog, turn, model = _decided(museum, tracker, "end")
    step = engine.apply_observation(dialog, turn, 1, {}, Evidence(), model, museum, NOW)
    assert step.done and step.next is None
    assert step.dialog_values["status"] == "ended" and step.dialog_values["end_reason"] == "end_act"
    assert step.effects[1:] == (DialogEnded(1, "end_act"), Wake())


def test_an_observation_needs_the_current_decided_turn(
    museum: Domain, tracker: BeliefTracker
) -> None:
    model = FakeModel(tracker)
    opening = _open(museum, model, "wizard")
    dialog, turn = _stored(opening), opening.first.turn
    with pytest.raises(Conflict, match="not decided yet"):
        engine.apply_observation(dialog, turn, 1, {}, Evidence(), model, museum, NOW)
    with pytest.raises(Conflict, match="not current") as raised:
        engine.apply_observation(dialog, turn, 2, {}, Evidence(), model, museum, NOW)
    assert raised.value.extra == {"current_turn": 1}
    ended = replace(dialog, status="ended")
    with pytest.raises(Conflict, match="has ended"):
        engine.apply_observation(ended, turn, 1, {}, Evidence(), model, museum, NOW)


# ---- deciding --------------------------------------------------------------------------------
def test_the_wizards_act_runs_on_a_teacher_turn(museum: Domain, tracker: BeliefTracker) -> None:
    opening = _open(museum, FakeModel(tracker), "wizard")
    turn = replace(opening.first.turn, opened_at=NOW - timedelta(seconds=2))
    step = engine.apply_decision(
        _stored(opening), turn, 1, "offer_more", "More?", "wizard:w", museum, NOW
    )
    assert step.executed and step.decision is not None
    assert step.decision.provenance is Provenance.WIZARD
    assert step.decision.decision_latency_ms == 2000.0
    assert step.turn_values["label"] == step.turn_values["act"] == "offer_more"
    assert step.turn.speech_act == "More?" and step.turn.source == "wizard"
    assert step.effects == (Wake(step.turn), ActDecided.of(step.turn))
    with pytest.raises(Conflict, match="already decided"):
        engine.apply_decision(_stored(opening), step.turn, 1, "end", None, "w", museum, NOW)


def test_on_a_policy_turn_the_wizards_act_is_a_label(
    museum: Domain, tracker: BeliefTracker
) -> None:
    opening = _open(museum, FakeModel(tracker, act="present"), "autonomous")
    step = engine.apply_decision(
        _stored(opening), opening.first.turn, 1, "end", None, "wizard:w", museum, NOW
    )
    assert not step.executed and step.decision is None
    assert set(step.turn_values) == {"label", "label_by", "label_at"}
    (decided,) = step.effects
    assert decided == ActDecided.of(step.turn, executed=False)
    assert decided.action == "present" and decided.label == "end"


def test_mode_changes_and_unknown_acts(museum: Domain) -> None:
    assert engine.mode_change("dagger", 0.5, "wizard", None, False) == ("wizard", 1.0)
    assert engine.mode_change("wizard", 1.0, "dagger", 0.3, False) == ("dagger", 0.3)
    with pytest.raises(Conflict):
        engine.mode_change("wizard", 1.0, "autonomous", None, False)
    with pytest.raises(InvalidInput, match="unknown act"):
        engine.check_act(museum, "dance", "action")


# ---- the codec -------------------------------------------------------------------------------
def test_evidence_survives_the_wire_and_the_store() -> None:
    evidence = Evidence(user_act={"affirm": 0.7, "negate": 0.3}, attention=0.8, o_more="true")
    stored = codec.stored_of_evidence(evidence)
    assert stored == {
        "user_act": [{"act": "affirm", "p": 0.7}, {"act": "negate", "p": 0.3}],
        "attention": 0.8,
        "o_more": "true",
    }
    wire = codec.wire_observation(4, stored)
    assert wire == {"turn": 4, **stored}
    assert codec.stored_of_wire({**wire, "o_quest": None}) == stored
    assert codec.evidence_of(stored) == evidence
    assert codec.evidence_of(None).is_empty and codec.evidence_of({}).is_empty


def test_csv_cells_round_trip_and_a_bad_attention_is_named() -> None:
    stored = {"user_act": [{"act": "affirm", "p": 1.0}], "attention": True, "o_quest": "none"}
    cells = codec.csv_cells(stored)
    fields = zip(codec.OBSERVATION_FIELDS, cells, strict=True)
    row = {name: "" if cell is None else str(cell) for name, cell in fields}
    assert codec.stored_of_csv(row) == stored
    with pytest.raises(codec.CellError, match="attention"):
        codec.stored_of_csv({"attention": "sometimes"})


def test_unknown_user_acts_and_values_are_refused_by_their_wire_name(museum: Domain) -> None:
    nbest = codec.evidence_of({"user_act": [{"act": "affirm", "p": 0.5}, {"act": "x", "p": 0.5}]})
    with pytest.raises(InvalidInput) as raised:
        codec.check_evidence(nbest, museum)
    assert raised.value.field == "user_act[1].act"
    with pytest.raises(InvalidInput) as raised:
        codec.check_evidence(Evidence(o_more="perhaps"), museum)
    assert raised.value.field == "o_more"


# ---- layering --------------------------------------------------------------------------------
@pytest.mark.parametrize("module", ["engine", "codec"])
def test_engine_and_codec_import_no_web_framework_and_no_database(module: str) -> None:
    tree = ast.parse((PACKAGE / "dialogs" / f"{module}.py").read_text())
    imported = {
        alias.name if isinstance(node, ast.Import) else node.module or ""
        for node in ast.walk(tree)
        if isinstance(node, ast.Import | ast.ImportFrom)
        for alias in node.names
    }
    allowed = ("ozmimic.belief", "ozmimic.domain", "ozmimic.errors", "ozmimic.learning")
    for name in imported:
        root = name.split(".")[0]
        assert root not in {"fastapi", "starlette", "sqlalchemy", "pydantic"}, name
        assert root != "ozmimic" or name.startswith(allowed), name


# ---- the live events ---------------------------------------------------------------------------
def _documented_payloads() -> dict[str, type[BaseModel]]:
    """Each documented event type's payload model (the one that is not the truncated one)."""
    payloads = {}
    for event in typing.get_args(LiveEventOut.model_fields["root"].annotation):
        (kind,) = typing.get_args(event.model_fields["type"].annotation)
        payload = event.model_fields["payload"].annotation
        (payloads[kind],) = set(typing.get_args(payload) or (payload,)) - {TruncatedPayload}
    return payloads


def test_the_bus_publishes_the_documented_types_and_the_engine_their_payloads() -> None:
    documented = _documented_payloads()
    assert set(documented) == set(EVENT_TYPES)
    announcements = typing.get_args(engine.Announcement)
    for announcement in announcements:
        model = documented[announcement.EVENT]
        sent = {f.name for f in dataclasses.fields(announcement)} - {"turn"}
        required = {name for name, field in model.model_fields.items() if field.is_required()}
        assert required <= sent <= set(model.model_fields), announcement
