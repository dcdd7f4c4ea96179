"""The protocol of the service-level imitation benchmark, driven only through REST.

One *run* = one wizard family and one seed, against a real ``ozmimic serve`` of its own
(fresh SQLite file, default settings):

1. ``wizard``: N_demo dialogs (visitors of the first population); the wizard reads the
   belief from ``GET /api/v1/dialogs/{id}`` and posts ``…/decisions``; the robot long-polls
   ``…/next-action`` and posts what its visitor did to ``…/observations``.
2. ``POST /api/v1/models/retrain`` (retried while another retrain runs), checked against
   ``GET /api/v1/models``: the active version must have learnt from the demonstrations.
3. ``autonomous``: N_auto dialogs; the policy acts; every act the robot receives is compared
   with the act the wizard would have chosen from the same belief (the watcher: from the
   same true state). The wizard posts nothing (the dialogs stay unlabelled).
4. ``dagger``: N_dagger dialogs (β as the server sets it), the visitors changing to the
   second population halfway; the wizard labels every turn. Each version is scored on the
   turns it suggested, which all belong to dialogs that ended after it was trained
   (checked against its ``data_window``).

The server retrains by itself every E ended dialogs (its scheduler, in every phase). The
robots stop at each multiple of E until that retrain has stored its version, as if a
dialog took minutes and a retrain seconds, as in a museum: so every version serves exactly
the E dialogs after it (Algorithm 1), whatever this machine's load does to a retrain.

Every turn's suggestion, version, source and label are read back from the server
(``GET /api/v1/dialogs/{id}``) once the dialog is over; the wizard's choices (and, for a
wizard that slips on purpose, what its rules said) are kept on the bench's side.
"""

from __future__ import annotations

import contextlib
import queue
import random
import tempfile
import threading
import time
from collections.abc import Callable, Iterable, Sequence
from contextlib import AbstractContextManager
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from bench.imitation.visitors import make_visitor
from bench.imitation.wizards import Marginals, Wizard, get_wizard

from ozmimic.client import ApiError, OzmimicClient
from ozmimic.settings import Settings

PHASES = ("wizard", "autonomous", "dagger")
DEFAULT_RETRAIN_EVERY = int(Settings.model_fields["retrain_every_dialogs"].default)
DEFAULT_RETRAIN_EXECUTOR = str(Settings.model_fields["retrain_executor"].default)
PHASE_CODE = {"wizard": 1, "autonomous": 2, "dagger": 3}
ECE_BINS = 10
_PREPARE_LOCK = threading.Lock()


@dataclass(frozen=True)
class ProtocolConfig:
    """Sizes of one run. ``extra_env`` goes to the server (``OZMIMIC_*``), e.g. a smaller E
    for a smoke test; the full protocol runs on the server's defaults."""

    wizard_dialogs: int = 60
    autonomous_dialogs: int = 20
    dagger_dialogs: int = 200
    visitors_before: str = "sim"
    visitors_after: str = "restless"
    robots: int = 4
    max_turns: int = 40
    # E: the server's default (ozmimic.settings: retrain_every_dialogs); set on the server
    # only when it differs from that default.
    retrain_every: int = DEFAULT_RETRAIN_EVERY
    # The server's default is "process": a child at SCHED_IDLE, which on a shared 2-core
    # machine (others' jobs, this bench's other runs) gets next to no CPU while anything
    # else runs; the same retrain in a thread of the server (see the README of bench).
    retrain_executor: str = "thread"
    # Where the wizard reads b_{t-1}: "answer" — the belief the API returned for the dialog
    # last (the POST /dialogs answer, then each observation's), checked against what
    # GET /api/v1/dialogs/{id} stores once the dialog is over; "dialog" — a GET of the
    # dialog before every decision, as a console would (one more request per turn).
    wizard_reads: str = "answer"
    extra_env: dict[str, str] = field(default_factory=dict)

    @classmethod
    def quick(cls, **overrides: Any) -> ProtocolConfig:
        values: dict[str, Any] = {
            "wizard_dialogs": 12,
            "autonomous_dialogs": 4,
            "dagger_dialogs": 16,
            "retrain_every": 4,
        }
        return cls(**{**values, **overrides})

    def server_env(self) -> dict[str, str]:
        env = dict(self.extra_env)
        if self.retrain_every != DEFAULT_RETRAIN_EVERY:
            env["OZMIMIC_RETRAIN_EVERY_DIALOGS"] = str(self.retrain_every)
        if self.retrain_executor != DEFAULT_RETRAIN_EXECUTOR:
            env["OZMIMIC_RETRAIN_EXECUTOR"] = self.retrain_executor
        return env

    def population(self, phase: str, index: int) -> str:
        if phase == "dagger" and index >= self.dagger_dialogs // 2:
            return self.visitors_after
        return self.visitors_before


@dataclass
class TurnRecord:
    """One turn: the server's record of it and the wizard's choice."""

    turn: int
    act: str  # executed (what the robot received)
    source: str  # wizard | policy
    version: int | None  # the model version that made the suggestion
    suggested: str | None
    confidence: float | None  # of the suggestion (the robot's act, on policy turns)
    wizard: str  # what the wizard chose (or would have chosen)
    rule: str  # what its rules said (differs only for the inconsistent wizard)
    label: str | None  # the label stored by the server

    @property
    def policy_act(self) -> str | None:
        """The policy's act: executed on a policy turn, suggested on a teacher turn."""
        return self.act if self.source == "policy" else self.suggested


@dataclass
class DialogRecord:
    phase: str
    index: int
    id: int
    population: str
    visitor: str  # the visitor's type
    beta: float
    turns: list[TurnRecord]
    ended_by: str  # end_act | max_turns
    belief_mismatches: int = 0  # decisions made from a belief the dialog does not store


# ---- the server --------------------------------------------------------------------------
@dataclass
class Server:
    """A started ``ozmimic serve`` and the credentials the bench uses."""

    url: str
    admin_token: str
    wizard_token: str
    stop: Callable[[], None]
    log_path: Path


def start_server(directory: Path, extra_env: dict[str, str] | None = None) -> Server:
    """``ozmimic serve`` on a free loopback port and a fresh, migrated SQLite file, with the
    accounts the tests seed (tests/fixtures: the same helpers bench/api.py uses)."""
    from tests.fixtures import live_server
    from tests.fixtures.database import sqlite_database
    from tests.fixtures.live_server import LiveServer
    from tests.fixtures.seeding import seed_accounts

    # A start costs ~14 s of CPU (imports); on this shared machine that can be minutes.
    live_server.START_TIMEOUT_SECONDS = max(live_server.START_TIMEOUT_SECONDS, 600.0)

    with _PREPARE_LOCK:  # alembic's migration context is global to the process
        database = sqlite_database(directory)
        url = database.__enter__()
        credentials = seed_accounts(url)
    server = LiveServer(url, credentials, directory / "server.log", extra_env=extra_env or {})
    try:
        server.start()
    except BaseException:  # interrupted while it starts: no server may outlive the bench
        server.kill()
        raise

    def stop() -> None:
        server.stop()
        database.__exit__(None, None, None)

    return Server(server.url, credentials.admin_token, credentials.wizard_token, stop, directory)


class Rest:
    """The REST calls of the protocol (``ozmimic.client``'s retries and idempotency keys)."""

    def __init__(self, url: str, token: str) -> None:
        self.client = OzmimicClient(url, token, timeout=60.0)

    def close(self) -> None:
        self.client.close()

    def get(self, path: str, **params: Any) -> Any:
        return self.client.request("GET", path, params=params or None).json()

    def post(self, path: str, body: dict[str, Any], *, idempotent: bool = True) -> Any:
        response = self.client.request("POST", path, json=body, idempotent=idempotent)
        return response.json() if response.content else None

    def next_action(self, dialog_id: int, wait: float = 10.0, attempts: int = 6) -> Any:
        for _ in range(attempts):
            response = self.client.request(
                "GET",
                f"/api/v1/dialogs/{dialog_id}/next-action",
                params={"wait": wait},
                timeout=wait + 30.0,
            )
            if response.status_code == 200:
                return response.json()
        raise RuntimeError(f"dialog {dialog_id}: no act after {attempts * wait:.0f} s")


def create_robot_tokens(server: Server, names: Sequence[str]) -> list[str]:
    admin = Rest(server.url, server.admin_token)
    try:
        return [
            admin.post(
                "/api/v1/tokens", {"name": n, "role": "robot", "robot": n}, idempotent=False
            )["token"]
            for n in names
        ]
    finally:
        admin.close()


# ---- one dialog --------------------------------------------------------------------------
def dialog_seed(seed: int, phase: str, index: int) -> int:
    return (seed * 1_000_003 + PHASE_CODE[phase] * 10_007 + index) % 2**31


def run_dialog(
    robot: Rest,
    wizard_rest: Rest,
    robot_name: str,
    wizard: Wizard,
    phase: str,
    index: int,
    seed: int,
    config: ProtocolConfig,
) -> DialogRecord:
    """One dialog through the REST contract; its turns read back from the server at the end."""
    population = config.population(phase, index)
    visitor = make_visitor(population, np.random.default_rng([seed, PHASE_CODE[phase], index]))
    slips = random.Random(f"{seed}:{phase}:{index}")
    opened = robot.post(
        "/api/v1/dialogs",
        {
            "robot": robot_name,
            "mode": phase,
            "seed": dialog_seed(seed, phase, index),
            "metadata": {"bench": "service_imitation", "phase": phase, "index": index},
        },
    )
    dialog_id = int(opened["id"])
    base = f"/api/v1/dialogs/{dialog_id}"
    choices: dict[int, tuple[str, str]] = {}
    seen: dict[int, Marginals] = {}  # the belief each decision was made from
    belief: Marginals = opened["belief"]  # b_0, as the API returned it
    ended_by = "max_turns"
    for turn in range(1, config.max_turns + 1):
        if config.wizard_reads == "dialog":
            # The wizard's console: the dialog as the API shows it, b_{t-1} for turn t.
            shown = wizard_rest.get(base)
            if shown["turn"] != turn:
                raise RuntimeError(f"dialog {dialog_id}: the server is at turn {shown['turn']}")
            belief = shown["belief"]
        seen[turn] = belief
        choice = wizard.choose(belief, visitor.truth, slips)
        choices[turn] = (choice.act, choice.rule)
        if phase != "autonomous":
            wizard_rest.post(f"{base}/decisions", {"turn": turn, "action": choice.act})
        action = robot.next_action(dialog_id)
        observed = visitor.react(action["action"])
        result = robot.post(f"{base}/observations", {"turn": turn, **observed})
        belief = result["belief"]  # b_t: what the wizard decides turn t + 1 from
        if result["done"]:
            ended_by = "end_act"
            break
    else:
        robot.post(f"{base}/end", {"reason": "max_turns"}, idempotent=False)
    detail = wizard_rest.get(base)
    # The belief each decision was made from must be the one the dialog stores: b_0 is the
    # dialog's first, b_{t-1} the belief stored with turn t - 1.
    stored_beliefs = {int(t["turn"]) + 1: t["belief"] for t in detail["turns"]}
    mismatches = 0
    for number, belief_seen in seen.items():
        stored_belief = stored_beliefs.get(number) if number > 1 else opened["belief"]
        mismatches += not _same_marginals(belief_seen, stored_belief)
    turns = []
    for stored in detail["turns"]:
        number = int(stored["turn"])
        if number not in choices or stored["act"] is None:
            continue
        suggestion = stored["suggestion"] or {}
        wizard_act, rule = choices[number]
        turns.append(
            TurnRecord(
                turn=number,
                act=stored["act"],
                source=stored["source"],
                version=stored["model_version_id"],
                suggested=suggestion.get("action"),
                confidence=suggestion.get("confidence"),
                wizard=wizard_act,
                rule=rule,
                label=stored["label"],
            )
        )
    return DialogRecord(
        phase=phase,
        index=index,
        id=dialog_id,
        population=population,
        visitor=visitor.truth.kind,
        beta=float(detail["beta"]),
        turns=turns,
        ended_by=ended_by,
        belief_mismatches=mismatches,
    )


def _same_marginals(a: Marginals | None, b: Marginals | None, tol: float = 1e-9) -> bool:
    if a is None or b is None or a.keys() != b.keys():
        return False
    return all(
        a[v].keys() == b[v].keys() and all(abs(a[v][k] - b[v][k]) <= tol for k in a[v]) for v in a
    )


def run_phase(
    server: Server,
    robots: Sequence[tuple[str, str]],
    wizard: Wizard,
    phase: str,
    n_dialogs: int,
    seed: int,
    config: ProtocolConfig,
    on_dialog: Callable[[DialogRecord], None] | None = None,
    first_index: int = 0,
) -> list[DialogRecord]:
    """Dialogs ``first_index`` … ``first_index + n_dialogs - 1`` of ``phase``, a few robots
    at once (one thread each)."""
    pending: queue.Queue[int] = queue.Queue()
    for index in range(first_index, first_index + n_dialogs):
        pending.put(index)
    records: dict[int, DialogRecord] = {}
    errors: list[BaseException] = []
    lock = threading.Lock()

    def work(name: str, token: str) -> None:
        robot, wizard_rest = Rest(server.url, token), Rest(server.url, server.wizard_token)
        try:
            while not errors:
                try:
                    index = pending.get_nowait()
                except queue.Empty:
                    return
                record = run_dialog(robot, wizard_rest, name, wizard, phase, index, seed, config)
                with lock:
                    records[index] = record
                if on_dialog is not None:
                    on_dialog(record)
        except BaseException as error:  # reported by the caller after every robot stopped
            with lock:
                errors.append(error)
        finally:
            robot.close()
            wizard_rest.close()

    threads = [threading.Thread(target=work, args=robot, daemon=True) for robot in robots]
    for thread in threads:
        thread.start()
    for thread in threads:
        thread.join()
    if errors:
        raise errors[0]
    return [records[i] for i in sorted(records)]


# ---- models ------------------------------------------------------------------------------
def retrain_now(server: Server, timeout: float = 300.0) -> dict[str, Any]:
    """``POST /api/v1/models/retrain``, again while another retrain is running (409)."""
    admin = Rest(server.url, server.admin_token)
    deadline = time.monotonic() + timeout
    try:
        while True:
            try:
                result: dict[str, Any] = admin.post("/api/v1/models/retrain", {}, idempotent=False)
                return result
            except ApiError as error:
                busy = error.status_code == 409 and error.body.get("status") == "skipped"
                if not busy or time.monotonic() > deadline:
                    raise
                time.sleep(0.5)
    finally:
        admin.close()


def list_versions(server: Server) -> list[dict[str, Any]]:
    admin = Rest(server.url, server.admin_token)
    try:
        versions: list[dict[str, Any]] = admin.get("/api/v1/models")
        return versions
    finally:
        admin.close()


def active_version(versions: Iterable[dict[str, Any]]) -> dict[str, Any]:
    return next(v for v in versions if v["active"])


# ---- scores ------------------------------------------------------------------------------
def agreement(pairs: Iterable[tuple[str | None, str]]) -> float | None:
    values = [a == b for a, b in pairs if a is not None]
    return float(np.mean(values)) if values else None


def expected_calibration_error(
    confidences: Sequence[float], correct: Sequence[bool], bins: int = ECE_BINS
) -> float | None:
    """Σ_b (n_b / n) · |accuracy_b − mean confidence_b| over equal-width confidence bins."""
    if not confidences:
        return None
    c = np.clip(np.asarray(confidences, dtype=float), 0.0, 1.0)
    hit = np.asarray(correct, dtype=float)
    which = np.minimum((c * bins).astype(int), bins - 1)
    total = 0.0
    for b in range(bins):
        members = which == b
        if members.any():
            total += members.mean() * abs(hit[members].mean() - c[members].mean())
    return float(total)


def _calibration(turns: Sequence[TurnRecord]) -> dict[str, Any]:
    scored = [t for t in turns if t.policy_act is not None and t.confidence is not None]
    confidences = [float(t.confidence) for t in scored if t.confidence is not None]
    correct = [t.policy_act == t.wizard for t in scored]
    return {
        "ece": expected_calibration_error(confidences, correct),
        "mean_confidence": float(np.mean(confidences)) if confidences else None,
        "turns": len(scored),
    }


def score_turns(turns: Sequence[TurnRecord]) -> dict[str, Any]:
    """Agreement of the policy's acts with the wizard's choices (and with its rules)."""
    return {
        "agreement": agreement((t.policy_act, t.wizard) for t in turns),
        "agreement_rule": agreement((t.policy_act, t.rule) for t in turns),
        "turns": sum(1 for t in turns if t.policy_act is not None),
        "policy_turns": sum(1 for t in turns if t.source == "policy"),
        "teacher_turns": sum(1 for t in turns if t.source == "wizard"),
        **{f"calibration_{k}": v for k, v in _calibration(turns).items()},
    }


def score_versions(
    dialogs: Sequence[DialogRecord], versions: Sequence[dict[str, Any]]
) -> list[dict[str, Any]]:
    """Each version on the turns it suggested, none of a dialog it learnt from."""
    info = {int(v["id"]): v for v in versions}
    by_version: dict[int, list[tuple[DialogRecord, TurnRecord]]] = {}
    for dialog in dialogs:
        for turn in dialog.turns:
            if turn.version is not None and turn.suggested is not None:
                by_version.setdefault(turn.version, []).append((dialog, turn))
    rows = []
    for version_id in sorted(by_version):
        version = info.get(version_id, {})
        window = set(version.get("data_window") or [])
        unseen = [(d, t) for d, t in by_version[version_id] if d.id not in window]
        turns = [t for _, t in unseen]
        gate = version.get("gate") or {}
        rows.append(
            {
                "version": version_id,
                "trigger": version.get("trigger"),
                "trained_on_dialogs": len(window),
                "gate": gate.get("decision"),
                "dialogs": len({d.id for d, _ in unseen}),
                "populations": sorted({d.population for d, _ in unseen}),
                "skipped_seen_turns": len(by_version[version_id]) - len(unseen),
                "betas": sorted({d.beta for d, _ in unseen}),
                **score_turns(turns),
            }
        )
    return rows


# ---- one run -----------------------------------------------------------------------------
@dataclass
class RunResult:
    wizard: str
    seed: int
    belief_deciding: bool
    autonomous: dict[str, Any]
    demonstration_retrain: dict[str, Any]
    dagger_versions: list[dict[str, Any]]
    dagger: dict[str, Any]
    demonstration_versions: list[dict[str, Any]]
    versions: list[dict[str, Any]]
    retrain_waits: list[dict[str, Any]]
    checks: dict[str, int]
    timings: dict[str, float]
    dialogs: list[dict[str, Any]] = field(default_factory=list, repr=False)

    def to_json(self) -> dict[str, Any]:
        return asdict(self)


Progress = Callable[[str, int], None]  # (phase, dialogs done in the run so far)


def _version_summary(v: dict[str, Any]) -> dict[str, Any]:
    metrics = v.get("metrics") or {}
    return {
        "id": v["id"],
        "source": v["source"],
        "trigger": v.get("trigger"),
        "active": v["active"],
        "trained_on_dialogs": len(v.get("data_window") or []),
        "gate": (v.get("gate") or {}).get("decision"),
        "gate_reason": (v.get("gate") or {}).get("reason"),
        "dagger_beta": v.get("dagger_beta"),
        "estimator": metrics.get("estimator"),
        "cv_accuracy": metrics.get("accuracy"),
        "held_out_accuracy": metrics.get("held_out_accuracy"),
        "retrain_seconds": (v.get("timings") or {}).get("total_seconds"),
    }


def wait_for_version(
    server: Server, covering: int, known: set[int], timeout: float = 300.0
) -> dict[str, Any]:
    """Wait for a new version whose data window holds dialog ``covering`` (the scheduler's
    retrain after the last E dialogs); its id and how long it took, or a timeout."""
    started = time.monotonic()
    while True:
        for version in list_versions(server):
            if int(version["id"]) not in known and covering in (version.get("data_window") or []):
                return {
                    "version": int(version["id"]),
                    "seconds": time.monotonic() - started,
                    "activated": bool(version["active"]),
                    "timed_out": False,
                }
        if time.monotonic() - started > timeout:
            return {"version": None, "seconds": timeout, "timed_out": True}
        time.sleep(0.25)


class Lifetime:
    """The dialogs of one run in order, stopping at every E ended dialogs for the server's
    own retrain (see the module docstring)."""

    def __init__(
        self,
        server: Server,
        robots: Sequence[tuple[str, str]],
        wizard: Wizard,
        seed: int,
        config: ProtocolConfig,
        on_dialog: Callable[[DialogRecord], None] | None,
    ) -> None:
        self.server, self.robots, self.wizard = server, robots, wizard
        self.seed, self.config, self.on_dialog = seed, config, on_dialog
        self.ended = 0  # dialogs ended so far
        self.watermark = 0  # dialogs ended when the last version was trained
        self.waits: list[dict[str, Any]] = []
        self.known = {int(v["id"]) for v in list_versions(server)}

    def run(self, phase: str, n: int, *, wait_at_end: bool = True) -> list[DialogRecord]:
        records: list[DialogRecord] = []
        every = self.config.retrain_every
        while len(records) < n:
            room = n - len(records) if every <= 0 else every - (self.ended - self.watermark)
            chunk = min(room, n - len(records))
            offset = len(records)
            batch = run_phase(
                self.server,
                self.robots,
                self.wizard,
                phase,
                chunk,
                self.seed,
                self.config,
                self.on_dialog,
                first_index=offset,
            )
            records.extend(batch)
            self.ended += len(batch)
            at_boundary = every > 0 and self.ended - self.watermark >= every
            if at_boundary and (wait_at_end or len(records) < n):
                waited = wait_for_version(self.server, batch[-1].id, self.known)
                waited.update(phase=phase, after_dialogs=self.ended)
                self.waits.append(waited)
                self.retrained(waited.get("version"))
        return records

    def retrained(self, version: int | None) -> None:
        self.watermark = self.ended
        self.known = {int(v["id"]) for v in list_versions(self.server)}
        if version is not None:
            self.known.add(version)


def run_protocol(
    wizard_name: str,
    seed: int,
    config: ProtocolConfig,
    progress: Progress | None = None,
    directory: Path | None = None,
    start_lock: AbstractContextManager[Any] | None = None,
    server: Server | None = None,
) -> RunResult:
    """The whole protocol for one wizard and seed against a server of its own.

    ``start_lock``, if given, is held while the server starts: runs in parallel then start
    their servers one after another (each start is seconds of imports), not all at once.
    ``server``: a fresh server started by the caller with ``config.server_env()`` (the
    tests' ``live_server_factory``); it is left running."""
    wizard = get_wizard(wizard_name)
    timings: dict[str, float] = {}
    started = time.perf_counter()
    done = 0

    def count(record: DialogRecord) -> None:
        nonlocal done
        done += 1
        if progress is not None:
            progress(record.phase, done)

    with tempfile.TemporaryDirectory(prefix="ozmimic-imitation-") as tmp:
        if server is None:
            with start_lock or contextlib.nullcontext():
                server = start_server(directory or Path(tmp), config.server_env())
        try:
            timings["server_start_seconds"] = time.perf_counter() - started
            names = [f"bench-{wizard_name}-{seed}-{i}" for i in range(config.robots)]
            robots = list(zip(names, create_robot_tokens(server, names), strict=True))
            if progress is not None:
                progress("wizard", 0)
            life = Lifetime(server, robots, wizard, seed, config, count)

            def phase(mode: str, n: int, **kwargs: Any) -> list[DialogRecord]:
                began = time.perf_counter()
                out = life.run(mode, n, **kwargs)
                timings[f"{mode}_seconds"] = time.perf_counter() - began
                return out

            # The retrain after the demonstrations is ours, not the scheduler's.
            demonstrations = phase("wizard", config.wizard_dialogs, wait_at_end=False)
            began = time.perf_counter()
            retrained = retrain_now(server)
            life.retrained(int(retrained["version"]["id"]))
            timings["retrain_seconds"] = time.perf_counter() - began
            after_demo = active_version(list_versions(server))
            learnt = {d.id for d in demonstrations} & set(after_demo.get("data_window") or [])
            autonomous = phase("autonomous", config.autonomous_dialogs)
            dagger = phase("dagger", config.dagger_dialogs, wait_at_end=False)
            versions = list_versions(server)
        finally:
            server.stop()
    everything = [*demonstrations, *autonomous, *dagger]
    auto_all = [t for d in autonomous for t in d.turns]
    auto_turns = [t for t in auto_all if t.version == after_demo["id"]]
    dagger_turns = [t for d in dagger for t in d.turns]
    timings["total_seconds"] = time.perf_counter() - started
    return RunResult(
        wizard=wizard_name,
        seed=seed,
        belief_deciding=wizard.belief_deciding,
        autonomous={
            **score_turns(auto_turns),
            "dialogs": len(autonomous),
            "version": after_demo["id"],
            "other_version_turns": len(auto_all) - len(auto_turns),
            "demonstrations_learnt": len(learnt),
            "demonstrations": len(demonstrations),
            "mean_turns": float(np.mean([len(d.turns) for d in autonomous])) if autonomous else 0,
            "ended_by_max_turns": sum(d.ended_by == "max_turns" for d in autonomous),
        },
        demonstration_retrain={
            "version": retrained["version"]["id"],
            "activated": retrained["activated"],
            "reason": retrained["reason"],
            "seconds": retrained["seconds"],
        },
        dagger_versions=score_versions(dagger, versions),
        dagger={
            **score_turns(dagger_turns),
            "dialogs": len(dagger),
            "mean_turns": float(np.mean([len(d.turns) for d in dagger])) if dagger else 0,
            "ended_by_max_turns": sum(d.ended_by == "max_turns" for d in dagger),
            **{
                f"{population}_{k}": v
                for population in sorted({d.population for d in dagger})
                for k, v in score_turns(
                    [t for d in dagger if d.population == population for t in d.turns]
                ).items()
                if k in ("agreement", "agreement_rule", "turns")
            },
        },
        demonstration_versions=score_versions(demonstrations, versions),
        versions=[_version_summary(v) for v in versions],
        retrain_waits=life.waits,
        checks={
            "dialogs": len(everything),
            "turns": sum(len(d.turns) for d in everything),
            "belief_mismatches": sum(d.belief_mismatches for d in everything),
            "retrain_waits_timed_out": sum(bool(w.get("timed_out")) for w in life.waits),
        },
        timings=timings,
        dialogs=[
            {
                "phase": d.phase,
                "index": d.index,
                "id": d.id,
                "population": d.population,
                "visitor": d.visitor,
                "beta": d.beta,
                "ended_by": d.ended_by,
                "turns": [asdict(t) for t in d.turns],
            }
            for d in everything
        ],
    )
