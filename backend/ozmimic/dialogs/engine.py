"""The turn engine: what a request does to a dialog, as pure functions over plain data.

No SQLAlchemy here, no clock and no randomness of its own. The service loads a
`DialogState` (and its current `TurnState`), calls one function of this module, stores
what it returns (rows and column values) and, once that has committed, emits the effects
it returns (live events and long-poll wake-ups), in their order:

    load → engine → persist → emit

- `open_dialog`: a new dialog's row and its first turn;
- `open_turn` / `who_acts`: turn n becomes current; the mode (and in dagger the β coin,
  through `ozmimic.learning.lifelong.mixture_act`) says whether the wizard or the policy
  acts; a policy turn is decided at once;
- `apply_observation`: the filter update b_{t-1} → b_t with the active θ, the dialog's
  advance or end, and the next turn;
- `apply_decision`: the wizard's act executed on a teacher turn, or a label on a policy turn.

Every executed act carries its `Provenance` (who decided, stored with the mode in force),
and `who_acts` answers with a `TurnPlan`. In supervised mode the plan is a proposal: the
turn stores a deadline (`propose`), the wizard may decide or `hold` first, and the
deadline worker stores `commit_at_deadline` if nobody did; `take_current_turn` acts on
the waiting turn after a mode switch.
"""

from __future__ import annotations

import random
from collections.abc import Mapping
from dataclasses import dataclass, fields, replace
from datetime import datetime, timedelta
from enum import StrEnum
from functools import cache
from typing import Any, ClassVar, Protocol

import numpy as np

from ozmimic.belief import BeliefState, Evidence, ImpossibleEvidenceError
from ozmimic.domain import Domain
from ozmimic.errors import Conflict, InvalidInput

__all__ = [
    "DEFAULT_BETA",
    "DEFAULT_COUNTDOWN_SECONDS",
    "LABELLING",
    "ActDecided",
    "Actor",
    "Announcement",
    "Decision",
    "DecisionStep",
    "DialogEnded",
    "DialogOpened",
    "DialogOpening",
    "DialogState",
    "Effect",
    "Labelled",
    "ModeChanged",
    "ObservationStep",
    "Observed",
    "ProposalShown",
    "Provenance",
    "Scheduled",
    "SuggestionShown",
    "TurnChange",
    "TurnModel",
    "TurnOpening",
    "TurnPlan",
    "TurnState",
    "Wake",
    "apply_decision",
    "apply_observation",
    "check_act",
    "check_open",
    "commit_at_deadline",
    "current_turn",
    "end_dialog",
    "hold",
    "marginals_json",
    "mode_change",
    "next_act",
    "open_dialog",
    "open_turn",
    "pending_of",
    "propose",
    "take_current_turn",
    "waiting_for",
    "who_acts",
]

DEFAULT_BETA = {"wizard": 1.0, "dagger": 0.5, "autonomous": 0.0, "supervised": 1.0}
NO_POLICY = "no trained policy is active yet"
DEFAULT_COUNTDOWN_SECONDS = 3.0  # settings.supervised_countdown_seconds' default


# ---- who acts, and who decided ------------------------------------------------------------
class Actor(StrEnum):
    """Who acts in a turn just opened."""

    WIZARD = "wizard"  # the turn waits for the wizard's act
    POLICY = "policy"  # the policy's act is executed at once
    PROPOSAL = "proposal"  # supervised: the policy's act is proposed, with a deadline


class Provenance(StrEnum):
    """Who decided the act a turn executed (``turns.provenance``). Only a person's click
    (``WIZARD``, ``ACCEPT``) is a teacher label; the others leave the turn unlabelled."""

    WIZARD = "wizard"  # the wizard's click on a teacher turn
    ACCEPT = "accept"  # the wizard explicitly accepted the shown suggestion
    DEADLINE = "deadline"  # supervised: the proposal nobody overrode, at its deadline
    POLICY = "policy"  # the policy, in a dialog run autonomously
    BETA_COIN = "coin"  # the policy, because the dagger β coin gave it the turn


LABELLING = frozenset({Provenance.WIZARD, Provenance.ACCEPT})


@dataclass(frozen=True, slots=True)
class TurnPlan:
    """`who_acts`' answer: the actor, the provenance of the act if the policy acts now,
    and the β coin drawn for a dagger turn (stored with the turn)."""

    actor: Actor
    provenance: Provenance | None = None
    beta_coin: float | None = None


# ---- what the engine reads ------------------------------------------------------------------
class TurnModel(Protocol):
    """The active model version as the engine uses it (`registry.cache.LoadedModel`)."""

    @property
    def version_id(self) -> int: ...

    @property
    def tracker(self) -> Any: ...  # ozmimic.belief.BeliefTracker

    @property
    def policy(self) -> Any | None: ...

    @property
    def dagger_beta(self) -> float | None: ...

    def suggest(self, features: Any, k: int = 3) -> dict[str, Any] | None: ...


@dataclass(frozen=True, slots=True)
class DialogState:
    """A dialog as the turn loop reads it: the one dialog type between repository, engine
    and service (answers are built from the stored row)."""

    id: int
    robot: str
    mode: str
    beta: float
    status: str
    current_turn: int
    seed: int
    belief: dict[str, Any] | None = None  # the filter's state b_{t-1}; read for observations


@dataclass(frozen=True, slots=True)
class TurnState:
    """The current turn's columns that deciding and observing read (``opened_at`` aware)."""

    id: int
    turn: int
    opened_at: datetime
    teacher_turn: bool | None
    act: str | None
    summary_act: int | None
    speech_act: str | None
    source: str | None
    confidence: float | None
    decided_by: str | None
    label: str | None
    suggestion: dict[str, Any] | None = None  # set on opening; the loop's read leaves it out
    # supervised: the proposal's deadline (None: none, or a "confirm" act) and the hold.
    proposal_deadline: datetime | None = None
    held: bool = False


@cache
def _turn_fields() -> frozenset[str]:
    return frozenset(f.name for f in fields(TurnState))


def _mirror(turn: TurnState, values: Mapping[str, Any]) -> TurnState:
    """``turn`` with the written ``values`` that it holds."""
    held = _turn_fields()
    return replace(turn, **{name: value for name, value in values.items() if name in held})


@dataclass(frozen=True, slots=True)
class Decision:
    """The act a turn executes and who decided it."""

    act: str
    summary_act: int
    speech_act: str | None
    source: str  # the contract's Source: "wizard" | "policy"
    decided_by: str  # a person's label, or "policy:v<version>"
    provenance: Provenance
    decided_at: datetime
    decision_latency_ms: float
    confidence: float | None = None
    mode: str | None = None  # the dialog's mode when decided

    def columns(self) -> dict[str, Any]:
        """The turn's columns that record it (a decided turn has no pending proposal)."""
        values: dict[str, Any] = {
            "act": self.act,
            "summary_act": self.summary_act,
            "speech_act": self.speech_act,
            "source": self.source,
            "decided_by": self.decided_by,
            "decided_at": self.decided_at,
            "decision_latency_ms": self.decision_latency_ms,
            "provenance": self.provenance.value,
            "mode": self.mode,
            "proposal_deadline": None,
            "held": False,
        }
        if self.confidence is not None:
            values["confidence"] = self.confidence
        return values


def _decision(
    turn: TurnState,
    act: str,
    speech_act: str | None,
    decided_by: str,
    provenance: Provenance,
    domain: Domain,
    now: datetime,
    confidence: float | None = None,
    mode: str | None = None,
) -> Decision:
    source = "wizard" if provenance in LABELLING else "policy"
    latency = (now - turn.opened_at).total_seconds() * 1000.0
    summary = domain.summary_of(act)
    return Decision(
        act, summary, speech_act, source, decided_by, provenance, now, latency, confidence, mode
    )


# ---- what the engine announces --------------------------------------------------------------
class _Event:
    """A live event: its type, the turn it is about, the rest is its payload."""

    __slots__ = ()
    EVENT: ClassVar[str]
    turn: int

    def payload(self) -> dict[str, Any]:
        event: Any = self  # every subclass is a dataclass
        return {f.name: getattr(self, f.name) for f in fields(event) if f.name != "turn"}


@dataclass(frozen=True, slots=True)
class DialogOpened(_Event):
    EVENT: ClassVar[str] = "dialog.opened"
    turn: int
    dialog: dict[str, Any]  # the answer of POST /api/v1/dialogs


@dataclass(frozen=True, slots=True)
class SuggestionShown(_Event):
    EVENT: ClassVar[str] = "suggestion"
    turn: int
    suggestion: dict[str, Any] | None
    teacher_turn: bool
    decided: bool


@dataclass(frozen=True, slots=True)
class ActDecided(_Event):
    EVENT: ClassVar[str] = "decision"
    turn: int
    action: str | None
    summary_act: int | None
    speech_act: str | None
    source: str | None
    confidence: float | None
    executed: bool
    label: str | None
    decided_by: str | None

    @classmethod
    def of(cls, turn: TurnState, executed: bool = True) -> ActDecided:
        return cls(
            turn.turn,
            turn.act,
            turn.summary_act,
            turn.speech_act,
            turn.source,
            turn.confidence,
            executed,
            turn.label,
            turn.decided_by,
        )


@dataclass(frozen=True, slots=True)
class Observed(_Event):
    EVENT: ClassVar[str] = "observation"
    turn: int
    observation: dict[str, Any]  # as stored
    belief: dict[str, dict[str, float]]  # marginals of b_turn
    done: bool


@dataclass(frozen=True, slots=True)
class DialogEnded(_Event):
    EVENT: ClassVar[str] = "dialog.ended"
    turn: int
    reason: str


@dataclass(frozen=True, slots=True)
class Labelled(_Event):
    EVENT: ClassVar[str] = "label"
    turn: int
    label: str | None


@dataclass(frozen=True, slots=True)
class ModeChanged(_Event):
    """A wizard switched the dialog's mode; it applies from ``turn`` (the current one)."""

    EVENT: ClassVar[str] = "mode"
    turn: int
    mode: str
    beta: float
    previous_mode: str


@dataclass(frozen=True, slots=True)
class ProposalShown(_Event):
    """supervised: what the current turn waits for (``pending`` of GET /dialogs/{id})."""

    EVENT: ClassVar[str] = "proposal"
    turn: int
    action: str | None
    confidence: float | None
    deadline: str | None  # RFC 3339
    held: bool
    waiting_for: str  # "deadline" | "confirmation" | "wizard"


@dataclass(frozen=True, slots=True)
class Scheduled:
    """A proposal's deadline was stored: wake the deadline worker to sleep until it."""

    deadline: datetime


@dataclass(frozen=True, slots=True)
class Wake:
    """Wake the dialog's long-polls, handing them the decided turn (None: look again)."""

    turn: TurnState | None = None


Announcement = (
    DialogOpened
    | SuggestionShown
    | ActDecided
    | Observed
    | DialogEnded
    | Labelled
    | ModeChanged
    | ProposalShown
)
Effect = Announcement | Wake | Scheduled


# ---- checks ------------------------------------------------------------------------------------
def check_act(domain: Domain, act: str, field: str) -> None:
    if act not in domain.system_act_names:
        known = ", ".join(domain.system_act_names)
        raise InvalidInput(f"{field}: unknown act {act!r}; known acts: {known}", field=field)


def check_open(dialog_id: int, status: str) -> None:
    if status != "open":
        raise Conflict(f"dialog {dialog_id} has ended", field="dialog_id", status="ended")


def current_turn(dialog: DialogState, number: int, turn: TurnState | None) -> TurnState:
    """``turn``, the row of the dialog's current turn, if ``number`` names it."""
    check_open(dialog.id, dialog.status)
    if number != dialog.current_turn:
        raise Conflict(
            f"turn {number} is not current; the current turn is {dialog.current_turn}",
            field="turn",
            current_turn=dialog.current_turn,
        )
    if turn is None:  # only a broken database gets here
        raise Conflict(f"turn {number} of dialog {dialog.id} is missing", field="turn")
    return turn


def next_act(dialog: DialogState, turn: TurnState | None) -> TurnState | None:
    """The current turn once its act is decided (what the robot's poll answers)."""
    check_open(dialog.id, dialog.status)
    return turn if turn is not None and turn.act is not None else None


def marginals_json(marginals: Mapping[str, Mapping[Any, float]]) -> dict[str, dict[str, float]]:
    return {var: {str(k): float(p) for k, p in dist.items()} for var, dist in marginals.items()}


# ---- opening a dialog and its turns -----------------------------------------------------------
@dataclass(frozen=True, slots=True)
class TurnOpening:
    """Turn n made current: its row (without ``dialog_id``), the turn, what to announce."""

    row: dict[str, Any]
    turn: TurnState
    plan: TurnPlan
    effects: tuple[Effect, ...]


@dataclass(frozen=True, slots=True)
class DialogOpening:
    """A new dialog: its row (table attribute names), its state (id 0 until stored) and its
    first turn. Its ``dialog.opened`` event echoes the answer, which the service builds."""

    row: dict[str, Any]
    dialog: DialogState
    first: TurnOpening


class _DrawnCoin(np.random.Generator):
    """A generator whose one draw is a coin already drawn (and stored with the turn)."""

    _bits = np.random.PCG64(0)  # never drawn from

    def __init__(self, coin: float) -> None:
        super().__init__(self._bits)
        self.coin = coin

    def random(self, *args: Any, **kwargs: Any) -> Any:
        return self.coin


def who_acts(dialog: DialogState, number: int, suggestion: Mapping[str, Any] | None) -> TurnPlan:
    """Wizard or policy for turn ``number``. Autonomous falls back to the wizard only if the
    active version lost its policy; dagger is π = β π* + (1 − β) π̂ with a coin seeded by
    dialog and turn, so the draw is reproducible."""
    policy_act = None if suggestion is None else str(suggestion["action"])
    if dialog.mode == "dagger":
        coin = random.Random(f"{dialog.seed}:{number}").random()
        if policy_act is None:  # π̂ does not exist yet: π = π*
            return TurnPlan(Actor.WIZARD, beta_coin=coin)
        # Imported only once a policy exists: the learning package pulls in scikit-learn,
        # which a process serving only the hand-crafted model never loads.
        from ozmimic.learning.lifelong import mixture_act

        _, by_teacher = mixture_act("", policy_act, dialog.beta, _DrawnCoin(coin))
        if by_teacher:
            return TurnPlan(Actor.WIZARD, beta_coin=coin)
        return TurnPlan(Actor.POLICY, Provenance.BETA_COIN, coin)
    if dialog.mode == "wizard" or policy_act is None:
        return TurnPlan(Actor.WIZARD)
    if dialog.mode == "supervised":
        return TurnPlan(Actor.PROPOSAL)
    return TurnPlan(Actor.POLICY, Provenance.POLICY)


def open_turn(
    dialog: DialogState,
    number: int,
    posterior: Any,
    model: TurnModel,
    domain: Domain,
    now: datetime,
    countdown_seconds: float = DEFAULT_COUNTDOWN_SECONDS,
) -> TurnOpening:
    """Make turn ``number`` current with the suggestion from φ(``posterior``).
    ``countdown_seconds``: a supervised proposal's countdown unless the act has its own."""
    suggestion = model.suggest(posterior.features)
    plan = who_acts(dialog, number, suggestion)
    # A proposal is a teacher turn: the wizard's act, if it comes first, is executed.
    teacher_turn = plan.actor is not Actor.POLICY
    row: dict[str, Any] = {
        "turn": number,
        "opened_at": now,
        "model_version_id": model.version_id,
        "features": [float(x) for x in posterior.features],
        "suggestion": suggestion,
        "excluded": False,
        "beta_coin": plan.beta_coin,
        "teacher_turn": teacher_turn,
    }
    turn = TurnState(
        0, number, now, teacher_turn, None, None, None, None, None, None, None, suggestion
    )
    effects: list[Effect] = []
    proposal: list[Effect] = []
    if plan.provenance is not None and suggestion is not None:
        decision = _decision(
            turn,
            suggestion["action"],
            None,
            f"policy:v{model.version_id}",
            plan.provenance,
            domain,
            now,
            suggestion["confidence"],
            dialog.mode,
        )
        row.update(decision.columns())
        turn = _mirror(turn, decision.columns())
    elif plan.actor is Actor.PROPOSAL and suggestion is not None:
        values = propose(domain, suggestion, now, countdown_seconds)
        row.update(values)
        turn = _mirror(turn, values)
        proposal = list(proposal_effects(dialog, turn))
    effects.append(SuggestionShown(number, suggestion, teacher_turn, turn.act is not None))
    if turn.act is not None:
        effects += [Wake(turn), ActDecided.of(turn)]
    elif dialog.mode == "supervised" and not proposal:
        proposal = list(proposal_effects(dialog, turn))  # no policy: says it waits
    effects += proposal
    return TurnOpening(row, turn, plan, tuple(effects))


# ---- supervised: proposals, deadlines, holds ----------------------------------------------------


def propose(
    domain: Domain, suggestion: Mapping[str, Any], now: datetime, countdown_seconds: float
) -> dict[str, Any]:
    """The turn's columns of a proposal of ``suggestion``'s act: a deadline after the act's
    countdown (the default if it has none), or none for an act that needs a confirmation."""
    act = domain.system_act(str(suggestion["action"]))
    if act.supervised == "confirm":
        return {"proposal_deadline": None, "held": False}
    seconds = act.countdown_seconds if act.countdown_seconds is not None else countdown_seconds
    return {"proposal_deadline": now + timedelta(seconds=seconds), "held": False}


def waiting_for(turn: TurnState) -> str:
    """What an undecided supervised turn waits for."""
    if turn.suggestion is None or turn.held:
        return "wizard"
    return "deadline" if turn.proposal_deadline is not None else "confirmation"


def pending_of(dialog: DialogState, turn: TurnState | None) -> ProposalShown | None:
    """The supervised dialog's current turn as ``pending`` shows it (None: nothing pends)."""
    if dialog.mode != "supervised" or dialog.status != "open" or turn is None:
        return None
    if turn.act is not None:
        return None
    suggestion = turn.suggestion or {}
    # A held proposal has no clock: it waits for the wizard (the stored deadline stays, unused).
    deadline = None if turn.held else turn.proposal_deadline
    return ProposalShown(
        turn.turn,
        suggestion.get("action"),
        suggestion.get("confidence"),
        None if deadline is None else deadline.isoformat(),
        turn.held,
        waiting_for(turn),
    )


def proposal_effects(dialog: DialogState, turn: TurnState) -> tuple[Effect, ...]:
    shown = pending_of(dialog, turn)
    if shown is None:
        return ()
    if turn.proposal_deadline is not None and not turn.held:
        return (shown, Scheduled(turn.proposal_deadline))
    return (shown,)


@dataclass(frozen=True, slots=True)
class TurnChange:
    """Values written to the current turn, the turn as written, what to announce."""

    turn_values: dict[str, Any]
    turn: TurnState
    effects: tuple[Effect, ...]


def hold(dialog: DialogState, turn: TurnState | None, number: int) -> TurnChange:
    """Stop a proposal's clock until a wizard decides."""
    current = current_turn(dialog, number, turn)
    if dialog.mode != "supervised" or current.act is not None:
        raise Conflict(
            f"turn {number} has no pending proposal to hold", field="turn", status="not_pending"
        )
    values: dict[str, Any] = {"held": True}
    written = _mirror(current, values)
    return TurnChange(values, written, proposal_effects(dialog, written))


def commit_at_deadline(
    dialog: DialogState,
    turn: TurnState,
    model_version_id: int | None,
    domain: Domain,
    now: datetime,
) -> TurnChange:
    """The proposal nobody overrode or held, executed at its deadline: the policy's act,
    and no label (the store writes it only if the turn is still undecided, unheld, due)."""
    if turn.suggestion is None:
        raise ValueError("a proposal needs a suggestion")
    suggestion = turn.suggestion
    decided_by = "policy" if model_version_id is None else f"policy:v{model_version_id}"
    decision = _decision(
        turn,
        str(suggestion["action"]),
        None,
        decided_by,
        Provenance.DEADLINE,
        domain,
        now,
        suggestion.get("confidence"),
        dialog.mode,
    )
    values = decision.columns()
    written = _mirror(turn, values)
    return TurnChange(values, written, (Wake(written), ActDecided.of(written)))


def take_current_turn(
    dialog: DialogState,
    turn: TurnState | None,
    suggestion: Mapping[str, Any] | None,
    model_version_id: int,
    domain: Domain,
    now: datetime,
    countdown_seconds: float = DEFAULT_COUNTDOWN_SECONDS,
) -> TurnChange | None:
    """After a mode switch (``dialog`` in its new mode): the policy takes the waiting
    undecided turn (autonomous), proposes for it (supervised), or a proposal is withdrawn
    (any other mode). None: nothing changes."""
    if dialog.status != "open" or turn is None or turn.act is not None:
        return None
    values: dict[str, Any] = {}
    if suggestion is not None and turn.suggestion is None:
        values["suggestion"] = dict(suggestion)
    if dialog.mode == "autonomous" and suggestion is not None:
        decision = _decision(
            turn,
            str(suggestion["action"]),
            None,
            f"policy:v{model_version_id}",
            Provenance.POLICY,
            domain,
            now,
            suggestion.get("confidence"),
            dialog.mode,
        )
        values.update(decision.columns(), teacher_turn=False)
        written = _mirror(turn, values)
        return TurnChange(values, written, (Wake(written), ActDecided.of(written)))
    if dialog.mode == "supervised":
        if suggestion is not None:
            values.update(propose(domain, suggestion, now, countdown_seconds))
        values["teacher_turn"] = True
        written = _mirror(turn, values)
        return TurnChange(values, written, proposal_effects(dialog, written))
    if turn.proposal_deadline is None and not turn.held and not values:
        return None
    values.update(proposal_deadline=None, held=False)
    return TurnChange(values, _mirror(turn, values), ())


def open_dialog(
    *,
    robot: str,
    mode: str,
    beta: float | None,
    exhibit: str | None,
    metadata: dict[str, Any],
    seed: int,
    created_by: str,
    model: TurnModel,
    domain: Domain,
    now: datetime,
    countdown_seconds: float = DEFAULT_COUNTDOWN_SECONDS,
) -> DialogOpening:
    """A dialog in ``mode`` (β: given, else the retrain's for dagger, else the default)."""
    if mode == "autonomous" and model.policy is None:
        raise Conflict(
            f"{NO_POLICY}: open the dialog in wizard or dagger mode "
            "(or retrain) before running autonomously",
            field="mode",
        )
    chosen = DEFAULT_BETA[mode] if beta is None else beta
    if mode == "dagger" and beta is None and model.dagger_beta is not None:
        chosen = model.dagger_beta  # β_i of Algorithm 1, set by the retrain
    if mode == "wizard":
        chosen = 1.0
    state = model.tracker.initial_state()
    posterior = model.tracker.posterior(state)
    belief = state.to_dict()
    row: dict[str, Any] = {
        "robot": robot,
        "mode": mode,
        "beta": chosen,
        "exhibit": exhibit,
        "meta": metadata,
        "status": "open",
        "current_turn": 1,
        "belief": belief,
        "marginals": marginals_json(posterior.marginals),
        "seed": seed,
        "model_version_id": model.version_id,
        "created_by": created_by,
        "created_at": now,
        "excluded": False,
    }
    dialog = DialogState(0, robot, mode, chosen, "open", 1, seed, belief)
    first = open_turn(dialog, 1, posterior, model, domain, now, countdown_seconds)
    return DialogOpening(row, dialog, first)


# ---- observing ---------------------------------------------------------------------------------
@dataclass(frozen=True, slots=True)
class ObservationStep:
    """o_t applied: the observed turn's values, the dialog's (written only if its current
    turn is still t), b_t's marginals, and the next turn unless the dialog ended."""

    turn_id: int
    turn_values: dict[str, Any]
    dialog_values: dict[str, Any]
    belief: dict[str, dict[str, float]]
    done: bool
    next: TurnOpening | None
    effects: tuple[Effect, ...]


def apply_observation(
    dialog: DialogState,
    turn: TurnState | None,
    number: int,
    observation: dict[str, Any],
    evidence: Evidence,
    model: TurnModel,
    domain: Domain,
    now: datetime,
    countdown_seconds: float = DEFAULT_COUNTDOWN_SECONDS,
) -> ObservationStep:
    """Report ``observation`` (stored form; ``evidence`` its decoding) for turn ``number``."""
    current = current_turn(dialog, number, turn)
    if current.act is None:
        raise Conflict(
            f"the act of turn {number} is not decided yet; poll next-action first",
            field="turn",
            current_turn=dialog.current_turn,
        )
    if dialog.belief is None:
        raise ValueError("apply_observation needs the dialog's belief state")
    try:
        state, posterior = model.tracker.update(
            BeliefState.from_dict(dialog.belief), act=current.act, evidence=evidence
        )
    except ImpossibleEvidenceError as error:
        raise InvalidInput(
            f"observation impossible under the model: {error}", field="observation"
        ) from error
    marginals = marginals_json(posterior.marginals)
    belief = state.to_dict()
    turn_values = {
        "observation": observation,
        "observed_at": now,
        "belief_state": belief,
        "marginals": marginals,
    }
    done = current.act == domain.end_act
    dialog_values: dict[str, Any] = {"belief": belief, "marginals": marginals}
    effects: list[Effect] = [Observed(number, observation, marginals, done)]
    following = None
    if done:
        dialog_values.update(status="ended", ended_at=now, end_reason="end_act")
        effects += [DialogEnded(number, "end_act"), Wake()]
    else:
        dialog_values.update(current_turn=number + 1)
        following = open_turn(dialog, number + 1, posterior, model, domain, now, countdown_seconds)
        effects += following.effects
    return ObservationStep(
        current.id, turn_values, dialog_values, marginals, done, following, tuple(effects)
    )


# ---- deciding ----------------------------------------------------------------------------------
@dataclass(frozen=True, slots=True)
class DecisionStep:
    """The wizard's act for the current turn: executed on a teacher turn, else a label."""

    turn_values: dict[str, Any]
    turn: TurnState  # as written
    executed: bool
    decision: Decision | None
    effects: tuple[Effect, ...]


def apply_decision(
    dialog: DialogState,
    turn: TurnState | None,
    number: int,
    act: str,
    speech_act: str | None,
    wizard: str,
    domain: Domain,
    now: datetime,
    accept: bool = False,
    reason: str | None = None,
) -> DecisionStep:
    """``wizard`` chose ``act`` for turn ``number``: it is the turn's label either way.
    ``accept``: the wizard accepted the shown suggestion (provenance ``accept`` if ``act``
    is the suggestion's); ``reason``: why, stored when ``act`` overrides the suggestion."""
    current = current_turn(dialog, number, turn)
    values: dict[str, Any] = {"label": act, "label_by": wizard, "label_at": now}
    suggested = None if current.suggestion is None else current.suggestion.get("action")
    if reason is not None and suggested is not None and act != suggested:
        values["label_reason"] = reason
    executed = bool(current.teacher_turn)
    decision = None
    if executed:
        if current.act is not None:
            raise Conflict(
                f"turn {number} is already decided ({current.act!r}); "
                "change its label with PUT .../turns/{turn}/label",
                field="turn",
                current_turn=dialog.current_turn,
            )
        accepted = accept and suggested is not None and act == suggested
        provenance = Provenance.ACCEPT if accepted else Provenance.WIZARD
        decision = _decision(
            current, act, speech_act, wizard, provenance, domain, now, mode=dialog.mode
        )
        values.update(decision.columns())
    written = _mirror(current, values)
    effects: list[Effect] = [Wake(written)] if executed else []
    effects.append(ActDecided.of(written, executed))
    return DecisionStep(values, written, executed, decision, tuple(effects))


# ---- the dialog as a whole ---------------------------------------------------------------------
def mode_change(
    mode: str, beta: float, new_mode: str | None, new_beta: float | None, has_policy: bool
) -> tuple[str, float]:
    """The (mode, β) a dialog switches to (`take_current_turn` then acts on the waiting
    turn); a supervised dialog without a policy waits for the wizard."""
    if new_mode == "autonomous" and not has_policy:
        raise Conflict(f"{NO_POLICY}: a dialog cannot run autonomously", field="mode")
    mode = mode if new_mode is None else new_mode
    beta = beta if new_beta is None else new_beta
    return mode, 1.0 if mode == "wizard" else beta


def end_dialog(
    turn: int, reason: str | None, now: datetime
) -> tuple[dict[str, Any], tuple[Effect, ...]]:
    """The values that end an open dialog at ``turn`` and what to announce."""
    why = reason or "requested"
    values = {"status": "ended", "ended_at": now, "end_reason": why}
    return values, (DialogEnded(turn, why), Wake())
