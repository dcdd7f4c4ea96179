"""Export and import: dialogs as JSONL (lossless) and CSV (one row per turn), models as
BIF and JSON, and plain CSV logs of Wizard-of-Oz sessions.

A JSONL line is one dialog with every turn, its tags, notes and annotation history. Only
instance-local references (row ids, model version ids) are left out, so exporting,
importing into another instance and exporting again gives the same bytes.
"""

from __future__ import annotations

import csv
import hashlib
import io
import json
import secrets
import tempfile
from collections.abc import Iterable, Iterator
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

from sqlalchemy.orm import Session

from ozmimic.db.base import aware, utcnow
from ozmimic.dialogs.codec import (
    OBSERVATION_FIELDS,
    CellError,
    csv_cells,
    evidence_of,
    stored_of_csv,
)
from ozmimic.dialogs.engine import marginals_json
from ozmimic.errors import InvalidInput
from ozmimic.orm import AnnotationEvent, Dialog, DialogNote, DialogTag, Turn
from ozmimic.registry.cache import LoadedModel
from ozmimic.review.repository import ReviewRepository
from ozmimic.review.schemas import ImportResult

FORMAT = "ozmimic.dialog/1"
DIALOG_FIELDS = [
    "robot",
    "mode",
    "beta",
    "exhibit",
    "status",
    "current_turn",
    "seed",
    "created_by",
    "end_reason",
    "excluded",
]
DIALOG_TIMES = ("created_at", "ended_at")
TURN_FIELDS = [
    "turn",
    "features",
    "suggestion",
    "beta_coin",
    "teacher_turn",
    "act",
    "summary_act",
    "speech_act",
    "source",
    "confidence",
    "decided_by",
    "mode",
    "provenance",
    "decision_latency_ms",
    "label",
    "label_by",
    "label_reason",
    "excluded",
    "observation",
    "belief_state",
    "marginals",
]
TURN_TIMES = ("opened_at", "decided_at", "label_at", "observed_at")
EVENT_FIELDS = ["turn", "field", "old_value", "new_value", "old_by", "actor", "reason"]
EVENT_TIMES = ("old_at", "at")
TURN_CSV_COLUMNS = [
    "dialog_id",
    "robot",
    "mode",
    "turn",
    "act",
    "summary_act",
    "speech_act",
    "source",
    "decided_by",
    "decision_latency_ms",
    "suggestion",
    "confidence",
    "label",
    "label_by",
    "excluded",
    "provenance",
    "dialog_mode",
    *OBSERVATION_FIELDS,
]


def _time(value: datetime | None) -> str | None:
    return None if value is None else aware(value).astimezone(UTC).isoformat()


def _parse_time(value: Any, field: str) -> datetime | None:
    if value is None:
        return None
    try:
        parsed = datetime.fromisoformat(str(value))
    except ValueError as error:
        raise InvalidInput(f"{field}: not an ISO 8601 time: {value!r}", field=field) from error
    return aware(parsed).astimezone(UTC)


def dialog_record(
    dialog: Dialog,
    turns: list[Turn],
    tags: list[DialogTag],
    notes: list[DialogNote],
    events: list[AnnotationEvent],
) -> dict[str, Any]:
    record: dict[str, Any] = {"format": FORMAT}
    record.update({f: getattr(dialog, f) for f in DIALOG_FIELDS})
    record.update({f: _time(getattr(dialog, f)) for f in DIALOG_TIMES})
    record["metadata"] = dialog.meta
    record["belief"] = dialog.belief
    record["marginals"] = dialog.marginals
    record["turns"] = [
        {
            **{f: getattr(t, f) for f in TURN_FIELDS},
            **{f: _time(getattr(t, f)) for f in TURN_TIMES},
        }
        for t in turns
    ]
    record["tags"] = [
        {"tag": t.tag, "created_by": t.created_by, "created_at": _time(t.created_at)} for t in tags
    ]
    record["notes"] = [
        {"turn": n.turn, "body": n.body, "author": n.author, "created_at": _time(n.created_at)}
        for n in notes
    ]
    record["history"] = [
        {
            **{f: getattr(e, f) for f in EVENT_FIELDS},
            **{f: _time(getattr(e, f)) for f in EVENT_TIMES},
        }
        for e in events
    ]
    return record


def export_jsonl(session: Session, dialog_ids: list[int], chunk: int = 200) -> Iterator[str]:
    """One line per dialog, oldest first; sorted keys make the bytes reproducible."""
    repo = ReviewRepository(session)
    for start in range(0, len(dialog_ids), chunk):
        ids = dialog_ids[start : start + chunk]
        turns = _group(repo.turns_of(ids))
        tags = _group(repo.tag_rows(ids))
        notes = _group(repo.notes(ids))
        events = _group(repo.events(ids))
        for dialog in repo.dialogs(ids):
            record = dialog_record(
                dialog,
                turns.get(dialog.id, []),
                tags.get(dialog.id, []),
                notes.get(dialog.id, []),
                events.get(dialog.id, []),
            )
            yield json.dumps(record, sort_keys=True, ensure_ascii=False) + "\n"


def _group(rows: Iterable[Any]) -> dict[int, list[Any]]:
    grouped: dict[int, list[Any]] = {}
    for row in rows:
        grouped.setdefault(row.dialog_id, []).append(row)
    return grouped


def belief_columns(domain: Any) -> list[tuple[str, str, str]]:
    """(column, variable, state) of the flattened belief b_t, in domain order."""
    columns = []
    for name, variable in domain.variables.items():
        if name == "a":
            continue
        for state in variable.states:
            columns.append((f"b.{name}={state}", name, state))
    return columns


def export_turns_csv(session: Session, dialog_ids: list[int], domain: Any) -> Iterator[str]:
    """One row per turn: act, source, label, observation and b_t flattened into columns."""
    repo = ReviewRepository(session)
    beliefs = belief_columns(domain)
    buffer = io.StringIO()
    writer = csv.writer(buffer, lineterminator="\n")
    writer.writerow(TURN_CSV_COLUMNS + [c for c, _, _ in beliefs])
    for start in range(0, len(dialog_ids), 200):
        ids = dialog_ids[start : start + 200]
        dialogs = {d.id: d for d in repo.dialogs(ids)}
        for turn in repo.turns_of(ids):
            dialog = dialogs[turn.dialog_id]
            suggestion = (turn.suggestion or {}).get("action")
            row: list[Any] = [
                dialog.id,
                dialog.robot,
                turn.mode or dialog.mode,  # the mode in force when this turn was decided
                turn.turn,
                turn.act,
                turn.summary_act,
                turn.speech_act,
                turn.source,
                turn.decided_by,
                turn.decision_latency_ms,
                suggestion,
                turn.confidence,
                turn.label,
                turn.label_by,
                int(bool(turn.excluded)),
                turn.provenance,
                dialog.mode,
            ]
            row += csv_cells(turn.observation)
            marginals = turn.marginals or {}
            row += [marginals.get(var, {}).get(state) for _, var, state in beliefs]
            writer.writerow(["" if v is None else v for v in row])
        yield buffer.getvalue()
        buffer.seek(0)
        buffer.truncate()
    yield buffer.getvalue()


def model_bif(loaded: LoadedModel) -> str:
    with tempfile.TemporaryDirectory() as directory:
        path = Path(directory) / "model.bif"
        loaded.model.write_bif(path)
        return path.read_text()


# ---- import ------------------------------------------------------------------------------
def _check_record(record: Any, line: int) -> dict[str, Any]:
    if not isinstance(record, dict) or record.get("format") != FORMAT:
        raise InvalidInput(f"line {line}: not an {FORMAT} record", field="file")
    missing = [f for f in (*DIALOG_FIELDS, "turns", "belief", "marginals") if f not in record]
    if missing:
        raise InvalidInput(f"line {line}: missing {', '.join(missing)}", field="file")
    return record


def record_digest(record: dict[str, Any]) -> str:
    """The record's identity, whatever the file's key order or spacing."""
    canonical = json.dumps(record, sort_keys=True, separators=(",", ":"), ensure_ascii=False)
    return hashlib.sha256(canonical.encode()).hexdigest()


def _recorded_here(repo: ReviewRepository, record: dict[str, Any]) -> int | None:
    """The dialog of this instance the record was exported from, if any: same robot, start,
    seed and executed acts (labels, tags and notes may have been edited since)."""
    try:
        created_at = _parse_time(record.get("created_at"), "created_at")
        seed = int(record["seed"])
    except (KeyError, TypeError, ValueError):
        return None
    acts = [t.get("act") for t in record["turns"]]
    for dialog in repo.dialogs_recorded_as(str(record.get("robot")), created_at, seed):
        if [t.act for t in repo.turns(dialog.id)] == acts:
            return dialog.id
    return None


def import_jsonl(session: Session, lines: Iterable[str], domain: Any) -> ImportResult:
    """Store every dialog of an export as new dialogs (new ids, no model version).

    A record imported before (by this or an earlier import) is skipped, not stored again:
    importing the same file twice must not double a study's data; nor is a dialog this
    instance recorded itself (its own export imported back)."""
    repo = ReviewRepository(session)
    ids: list[int] = []
    skipped: list[str] = []
    n_turns = 0
    for number, line in enumerate(lines, start=1):
        if not line.strip():
            continue
        try:
            record = _check_record(json.loads(line), number)
        except json.JSONDecodeError as error:
            raise InvalidInput(f"line {number}: not JSON ({error.msg})", field="file") from error
        for turn in record["turns"]:
            for name in ("act", "label"):
                if turn.get(name) is not None and turn[name] not in domain.system_act_names:
                    raise InvalidInput(
                        f"line {number}: turn {turn.get('turn')}: unknown act {turn[name]!r}",
                        field="file",
                    )
        digest = record_digest(record)
        earlier = repo.dialog_imported_as(digest)
        if earlier is not None:
            skipped.append(f"line {number}: already imported as dialog {earlier}")
            continue
        own = _recorded_here(repo, record)
        if own is not None:
            skipped.append(f"line {number}: this instance recorded it: dialog {own}")
            continue
        dialog = Dialog(
            **{f: record[f] for f in DIALOG_FIELDS},
            **{f: _parse_time(record.get(f), f) for f in DIALOG_TIMES},
            meta=record.get("metadata") or {},
            belief=record["belief"],
            marginals=record["marginals"],
            model_version_id=None,
            import_digest=digest,
        )
        repo.add(dialog)
        repo.add_all(
            [
                Turn(
                    dialog_id=dialog.id,
                    model_version_id=None,
                    **{f: t.get(f) for f in TURN_FIELDS if f != "excluded"},
                    excluded=bool(t.get("excluded")),
                    **{f: _parse_time(t.get(f), f) for f in TURN_TIMES},
                )
                for t in record["turns"]
            ]
        )
        repo.add_all(
            [
                DialogTag(
                    dialog_id=dialog.id,
                    tag=t["tag"],
                    created_by=t["created_by"],
                    created_at=_parse_time(t["created_at"], "created_at"),
                )
                for t in record.get("tags", [])
            ]
            + [
                DialogNote(
                    dialog_id=dialog.id,
                    turn=n.get("turn"),
                    body=n["body"],
                    author=n["author"],
                    created_at=_parse_time(n["created_at"], "created_at"),
                )
                for n in record.get("notes", [])
            ]
            + [
                AnnotationEvent(
                    dialog_id=dialog.id,
                    **{f: e.get(f) for f in EVENT_FIELDS},
                    **{f: _parse_time(e.get(f), f) for f in EVENT_TIMES},
                )
                for e in record.get("history", [])
            ]
        )
        ids.append(dialog.id)
        n_turns += len(record["turns"])
    return ImportResult(dialogs=len(ids), turns=n_turns, dialog_ids=ids, skipped=skipped)


def _csv_observation(row: dict[str, str], line: int) -> dict[str, Any]:
    try:
        return stored_of_csv(row)
    except CellError as error:
        raise InvalidInput(f"row {line}: {error}", field="file") from error


def import_woz_csv(
    session: Session, text: str, loaded: LoadedModel, domain: Any, actor: str
) -> ImportResult:
    """Plain WoZ logs (columns: dialog, turn, act, user_act, attention, o_more, o_quest and
    optionally label, robot): each dialog is filtered with `loaded`'s θ, the wizard's act
    is its teacher label unless a label column says otherwise."""
    from ozmimic.belief import ImpossibleEvidenceError

    reader = csv.DictReader(io.StringIO(text))
    required = {"dialog", "turn", "act"}
    if reader.fieldnames is None or not required <= set(reader.fieldnames):
        raise InvalidInput(f"the CSV needs the columns {sorted(required)}", field="file")
    groups: dict[str, list[tuple[int, dict[str, str]]]] = {}
    for line, row in enumerate(reader, start=2):
        groups.setdefault(row["dialog"], []).append((line, row))
    repo = ReviewRepository(session)
    ids, skipped, n_turns = [], [], 0
    for key, rows in groups.items():
        rows.sort(key=lambda item: int(item[1]["turn"]))
        state = loaded.tracker.initial_state()
        posterior = loaded.tracker.posterior(state)
        turns: list[Turn] = []
        try:
            for number, (line, row) in enumerate(rows, start=1):
                act = row["act"].strip()
                label = (row.get("label") or "").strip() or act
                for value in (act, label):
                    if value not in domain.system_act_names:
                        raise InvalidInput(f"row {line}: unknown act {value!r}", field="file")
                observation = _csv_observation(row, line)
                evidence = evidence_of(observation)
                turn = Turn(
                    turn=number,
                    opened_at=utcnow(),
                    features=[float(x) for x in posterior.features],
                    suggestion=loaded.suggest(posterior.features),
                    teacher_turn=True,
                    act=act,
                    summary_act=domain.summary_of(act),
                    source="wizard",
                    decided_by=f"import:{key}",
                    label=label,
                    label_by=actor,
                    label_at=utcnow(),
                    excluded=False,
                    observation=observation,
                    observed_at=utcnow(),
                    model_version_id=loaded.version_id,
                )
                state, posterior = loaded.tracker.update(state, act=act, evidence=evidence)
                turn.belief_state = state.to_dict()
                turn.marginals = marginals_json(posterior.marginals)
                turns.append(turn)
        except ImpossibleEvidenceError as error:
            skipped.append(f"dialog {key}: impossible under the current model ({error})")
            continue
        robot = (rows[0][1].get("robot") or "").strip() or "imported"
        dialog = repo.add(
            Dialog(
                robot=robot,
                mode="wizard",
                beta=1.0,
                exhibit=None,
                meta={"imported_from": key},
                status="ended",
                current_turn=len(turns),
                belief=state.to_dict(),
                marginals=marginals_json(posterior.marginals),
                seed=secrets.randbits(31),
                model_version_id=loaded.version_id,
                created_by=actor,
                ended_at=utcnow(),
                end_reason="imported",
                excluded=False,
            )
        )
        for turn in turns:
            turn.dialog_id = dialog.id
        repo.add_all(turns)
        ids.append(dialog.id)
        n_turns += len(turns)
    return ImportResult(dialogs=len(ids), turns=n_turns, dialog_ids=ids, skipped=skipped)
