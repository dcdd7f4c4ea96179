"""/api/v1/review: the research workbench (browse, replay, annotate, evaluate, transfer)."""

from __future__ import annotations

import json
from collections.abc import Iterator
from datetime import datetime
from typing import Annotated, Literal

from fastapi import APIRouter, Depends, Path, Query, UploadFile
from fastapi.responses import PlainTextResponse, StreamingResponse

from ozmimic.auth.deps import People, RequireRole
from ozmimic.auth.principal import Principal
from ozmimic.db.session import ReadSessionDep, SessionDep, UnitOfWorkRoute
from ozmimic.errors import InvalidInput
from ozmimic.registry.repository import ModelVersionRepository
from ozmimic.review import transfer
from ozmimic.review.evaluation import Evaluator
from ozmimic.review.repository import DialogFilter, ReviewRepository
from ozmimic.review.runtime import ReviewRuntime, RuntimeDep
from ozmimic.review.schemas import (
    TAG_PATTERN,
    AccuracyHistory,
    Agreement,
    AnnotationEventOut,
    Counterfactual,
    DialogPage,
    ExclusionIn,
    ImportResult,
    InterventionHistory,
    NoteIn,
    NoteOut,
    ParameterHistory,
    Replay,
    ReplayTurn,
    ReviewerCount,
    TagCount,
    TagIn,
    TurnLabelIn,
    VersionComparison,
    VersionMetrics,
)
from ozmimic.review.service import ReviewService, model_for

router = APIRouter(prefix="/api/v1/review", tags=["review"], route_class=UnitOfWorkRoute)
Importer = Annotated[Principal, Depends(RequireRole("researcher"))]
DialogId = Annotated[int, Path(ge=1, le=2**31 - 1)]
TurnNumber = Annotated[int, Path(ge=1, le=100_000)]
MAX_EXPORT_DIALOGS = 1_000_000


def dialog_filter(
    robot: Annotated[str | None, Query(max_length=128)] = None,
    mode: Annotated[Literal["wizard", "dagger", "autonomous"] | None, Query()] = None,
    status: Annotated[Literal["open", "ended"] | None, Query()] = None,
    created_from: Annotated[datetime | None, Query(description="created at or after")] = None,
    created_to: Annotated[datetime | None, Query(description="created before")] = None,
    model_version: Annotated[int | None, Query(ge=1)] = None,
    tag: Annotated[str | None, Query(pattern=TAG_PATTERN)] = None,
    user_type: Annotated[str | None, Query(max_length=64)] = None,
    unlabeled: Annotated[bool | None, Query(description="has decided, unlabeled turns")] = None,
    excluded: Annotated[bool | None, Query(description="excluded from training")] = None,
) -> DialogFilter:
    return DialogFilter(
        robot=robot,
        mode=mode,
        status=status,
        created_from=created_from,
        created_to=created_to,
        model_version_id=model_version,
        tag=tag,
        user_type=user_type,
        unlabeled=unlabeled,
        excluded=excluded,
    )


Filters = Annotated[DialogFilter, Depends(dialog_filter)]


# ---- browse and replay ---------------------------------------------------------------------
@router.get("/dialogs", operation_id="browseDialogs", response_model=DialogPage)
def browse_dialogs(
    principal: People,
    session: ReadSessionDep,
    runtime: RuntimeDep,
    filters: Filters,
    cursor: Annotated[int | None, Query(ge=1, description="next_cursor of the last page")] = None,
    limit: Annotated[int, Query(ge=1, le=500)] = 50,
) -> DialogPage:
    """Recorded dialogs, newest first, filtered; keyset pages (wizard, researcher)."""
    return ReviewService(session, runtime, principal).browse(filters, cursor, limit)


@router.get("/dialogs/{dialog_id}", operation_id="replayDialog", response_model=Replay)
def replay_dialog(
    dialog_id: DialogId, principal: People, session: ReadSessionDep, runtime: RuntimeDep
) -> Replay:
    """A dialog turn by turn: acts, observations, b_t, suggestions, labels, notes, tags."""
    return ReviewService(session, runtime, principal).replay(dialog_id)


@router.get(
    "/dialogs/{dialog_id}/counterfactual",
    operation_id="getCounterfactual",
    response_model=Counterfactual,
)
def get_counterfactual(
    dialog_id: DialogId,
    _: People,
    session: ReadSessionDep,
    runtime: RuntimeDep,
    version: Annotated[
        int | None, Query(ge=1, description="model version (default: active)")
    ] = None,
    teacher: Annotated[str | None, Query(description="polite | strict | guessing")] = None,
) -> Counterfactual:
    """What a model version's policy, or a scripted teacher, would have done each turn."""
    return Evaluator(session, runtime).counterfactual(dialog_id, version, teacher)


@router.get(
    "/dialogs/{dialog_id}/history",
    operation_id="getAnnotationHistory",
    response_model=list[AnnotationEventOut],
)
def get_annotation_history(
    dialog_id: DialogId,
    principal: People,
    session: ReadSessionDep,
    runtime: RuntimeDep,
    turn: Annotated[int | None, Query(ge=1)] = None,
) -> list[AnnotationEventOut]:
    """Every review change of the dialog (or one turn), oldest first, with old values."""
    return ReviewService(session, runtime, principal).history(dialog_id, turn)


# ---- annotate ------------------------------------------------------------------------------
@router.put(
    "/dialogs/{dialog_id}/turns/{turn}/label",
    operation_id="reviewTurnLabel",
    response_model=ReplayTurn,
)
def review_turn_label(
    dialog_id: DialogId,
    turn: TurnNumber,
    body: TurnLabelIn,
    principal: People,
    session: SessionDep,
    runtime: RuntimeDep,
) -> ReplayTurn:
    """Set or correct the teacher label of a turn; the replaced label is kept in history."""
    return ReviewService(session, runtime, principal).set_label(dialog_id, turn, body)


@router.put(
    "/dialogs/{dialog_id}/turns/{turn}/exclusion",
    operation_id="setTurnExclusion",
    response_model=ReplayTurn,
)
def set_turn_exclusion(
    dialog_id: DialogId,
    turn: TurnNumber,
    body: ExclusionIn,
    principal: People,
    session: SessionDep,
    runtime: RuntimeDep,
) -> ReplayTurn:
    """Leave a turn out of (or put it back into) the policy's training data."""
    return ReviewService(session, runtime, principal).set_turn_exclusion(dialog_id, turn, body)


@router.put(
    "/dialogs/{dialog_id}/exclusion", operation_id="setDialogExclusion", response_model=Replay
)
def set_dialog_exclusion(
    dialog_id: DialogId,
    body: ExclusionIn,
    principal: People,
    session: SessionDep,
    runtime: RuntimeDep,
) -> Replay:
    """Leave a whole dialog out of retraining (EM and policy), or put it back."""
    return ReviewService(session, runtime, principal).set_dialog_exclusion(dialog_id, body)


@router.post("/dialogs/{dialog_id}/tags", operation_id="addDialogTag", response_model=list[str])
def add_dialog_tag(
    dialog_id: DialogId, body: TagIn, principal: People, session: SessionDep, runtime: RuntimeDep
) -> list[str]:
    """Tag a dialog (e.g. `user:passive`, `gt:interested`); returns its tags."""
    return ReviewService(session, runtime, principal).add_tag(dialog_id, body.tag)


@router.delete(
    "/dialogs/{dialog_id}/tags/{tag}", operation_id="removeDialogTag", response_model=list[str]
)
def remove_dialog_tag(
    dialog_id: DialogId,
    tag: Annotated[str, Path(pattern=TAG_PATTERN)],
    principal: People,
    session: SessionDep,
    runtime: RuntimeDep,
) -> list[str]:
    """Remove a tag (the removal is recorded in the history); returns the remaining tags."""
    return ReviewService(session, runtime, principal).remove_tag(dialog_id, tag)


@router.post(
    "/dialogs/{dialog_id}/notes",
    operation_id="addDialogNote",
    response_model=NoteOut,
    status_code=201,
)
def add_dialog_note(
    dialog_id: DialogId, body: NoteIn, principal: People, session: SessionDep, runtime: RuntimeDep
) -> NoteOut:
    """Add a note to a dialog or one of its turns."""
    return ReviewService(session, runtime, principal).add_note(dialog_id, body)


@router.get("/tags", operation_id="listTags", response_model=list[TagCount])
def list_tags(principal: People, session: ReadSessionDep, runtime: RuntimeDep) -> list[TagCount]:
    """Every tag in use and how many dialogs carry it."""
    return ReviewService(session, runtime, principal).tags()


@router.get("/reviewers", operation_id="listReviewers", response_model=list[ReviewerCount])
def list_reviewers(
    principal: People, session: ReadSessionDep, runtime: RuntimeDep
) -> list[ReviewerCount]:
    """Everyone who changed a label, with how many changes."""
    return ReviewService(session, runtime, principal).reviewers()


@router.get("/agreement", operation_id="getAgreement", response_model=Agreement)
def get_agreement(
    principal: People,
    session: ReadSessionDep,
    runtime: RuntimeDep,
    reviewer_a: Annotated[str, Query(max_length=128)],
    reviewer_b: Annotated[str, Query(max_length=128)],
) -> Agreement:
    """Cohen's kappa of two reviewers' labels on the turns both of them labeled."""
    return ReviewService(session, runtime, principal).agreement(reviewer_a, reviewer_b)


# ---- dashboard -------------------------------------------------------------------------------
@router.get(
    "/metrics/versions/{version_id}",
    operation_id="getVersionMetrics",
    response_model=VersionMetrics,
)
def get_version_metrics(
    version_id: Annotated[int, Path(ge=1)],
    _: People,
    session: ReadSessionDep,
    runtime: RuntimeDep,
    tag: Annotated[str | None, Query(pattern=TAG_PATTERN)] = None,
    last: Annotated[int, Query(ge=1, le=2000, description="newest N ended dialogs")] = 500,
) -> VersionMetrics:
    """Table 3: per-act precision/recall, the confusion matrix and the reliability curve of
    a version's policy on the labeled turns of ended, non-excluded dialogs (optionally one
    tag) that it was not trained on, teaching dialogs left out; `evaluated_on` says which."""
    f = DialogFilter(status="ended", excluded=False, tag=tag)
    return Evaluator(session, runtime).version_metrics(version_id, f, last)


@router.get(
    "/metrics/compare", operation_id="compareVersionMetrics", response_model=VersionComparison
)
def compare_version_metrics(
    a: Annotated[int, Query(ge=1, le=2**31 - 1, description="one model version")],
    b: Annotated[int, Query(ge=1, le=2**31 - 1, description="the other model version")],
    _: People,
    session: ReadSessionDep,
    runtime: RuntimeDep,
    tag: Annotated[str | None, Query(pattern=TAG_PATTERN)] = None,
    last: Annotated[int, Query(ge=1, le=2000, description="newest N ended dialogs")] = 500,
) -> VersionComparison:
    """Table 3 of two versions side by side on the same dialogs: the labeled turns of the
    ended, non-excluded dialogs (optionally one tag) that neither version was trained on,
    teaching dialogs left out."""
    f = DialogFilter(status="ended", excluded=False, tag=tag)
    return Evaluator(session, runtime).compare(a, b, f, last)


@router.get(
    "/metrics/parameters", operation_id="getParameterHistory", response_model=ParameterHistory
)
def get_parameter_history(
    _: People,
    session: ReadSessionDep,
    runtime: RuntimeDep,
    variable: Annotated[list[str] | None, Query(description="e.g. g_more, u_quest")] = None,
) -> ParameterHistory:
    """Fig. 4: every learnable θ entry over the model versions."""
    return Evaluator(session, runtime).parameter_history(variable)


@router.get("/metrics/accuracy", operation_id="getAccuracyHistory", response_model=AccuracyHistory)
def get_accuracy_history(
    _: People,
    session: ReadSessionDep,
    runtime: RuntimeDep,
    subset: Annotated[list[str], Query(description="tags naming ground-truth subsets")],
    version: Annotated[list[int] | None, Query()] = None,
) -> AccuracyHistory:
    """Fig. 5: each trained version's accuracy on each ground-truth subset."""
    return Evaluator(session, runtime).accuracy_history(subset, version)


@router.get(
    "/metrics/interventions", operation_id="getInterventions", response_model=InterventionHistory
)
def get_interventions(
    _: People,
    session: ReadSessionDep,
    runtime: RuntimeDep,
    bucket: Annotated[int, Query(ge=1, le=1000)] = 20,
    last: Annotated[int, Query(ge=1, le=100_000)] = 2000,
) -> InterventionHistory:
    """The wizard's overrides per suggested turn, in blocks of `bucket` ended dialogs."""
    return Evaluator(session, runtime).interventions(bucket, last)


# ---- export and import -------------------------------------------------------------------------
def _export_ids(runtime: ReviewRuntime, filters: DialogFilter) -> list[int]:
    with runtime.read_sessionmaker() as session:
        return ReviewRepository(session).dialog_ids(filters, MAX_EXPORT_DIALOGS)


def _streamed(runtime: ReviewRuntime, ids: list[int], kind: str) -> Iterator[str]:
    # Its own read session: the request's session is closed before the body streams.
    with runtime.read_sessionmaker() as session:
        if kind == "jsonl":
            yield from transfer.export_jsonl(session, ids)
        else:
            yield from transfer.export_turns_csv(session, ids, runtime.domain)


def _attachment(
    runtime: ReviewRuntime, filters: DialogFilter, kind: str, media_type: str, filename: str
) -> StreamingResponse:
    """The filtered dialogs streamed as a download."""
    return StreamingResponse(
        _streamed(runtime, _export_ids(runtime, filters), kind),
        media_type=media_type,
        headers={"Content-Disposition": f'attachment; filename="{filename}"'},
    )


@router.get(
    "/export/dialogs.jsonl",
    operation_id="exportDialogsJsonl",
    response_class=StreamingResponse,
    responses={200: {"content": {"application/x-ndjson": {}}}},
)
def export_dialogs_jsonl(_: People, runtime: RuntimeDep, filters: Filters) -> StreamingResponse:
    """Dialogs (filtered like the browser) with every turn, one JSON object per line."""
    return _attachment(runtime, filters, "jsonl", "application/x-ndjson", "dialogs.jsonl")


@router.get(
    "/export/turns.csv",
    operation_id="exportTurnsCsv",
    response_class=StreamingResponse,
    responses={200: {"content": {"text/csv": {}}}},
)
def export_turns_csv(_: People, runtime: RuntimeDep, filters: Filters) -> StreamingResponse:
    """One row per turn, the belief b_t flattened into `b.<variable>=<state>` columns."""
    return _attachment(runtime, filters, "csv", "text/csv", "turns.csv")


@router.get(
    "/export/models/{version}.bif",
    operation_id="exportModelBif",
    response_class=PlainTextResponse,
    responses={200: {"content": {"text/plain": {}}}},
)
def export_model_bif(
    version: Annotated[str, Path(pattern=r"^(active|[0-9]{1,10})$")],
    _: People,
    session: ReadSessionDep,
    runtime: RuntimeDep,
) -> PlainTextResponse:
    """θ of a version (or `active`) as a BIF two-slice network (pgmpy reads it)."""
    loaded = model_for(session, runtime, None if version == "active" else int(version))
    return PlainTextResponse(
        transfer.model_bif(loaded),
        headers={"Content-Disposition": f'attachment; filename="model-{loaded.version_id}.bif"'},
    )


@router.get(
    "/export/models/{version}.json",
    operation_id="exportModelJson",
    response_class=PlainTextResponse,
    responses={200: {"content": {"application/json": {}}}},
)
def export_model_json(
    version: Annotated[str, Path(pattern=r"^(active|[0-9]{1,10})$")],
    _: People,
    session: ReadSessionDep,
    runtime: RuntimeDep,
) -> PlainTextResponse:
    """θ (DialogModel.to_dict) and the policy (ImitationPolicy.to_dict) of a version."""
    loaded = model_for(session, runtime, None if version == "active" else int(version))
    row = ModelVersionRepository(session).get(loaded.version_id)
    body = {
        "model_version_id": loaded.version_id,
        "domain": runtime.domain.name,
        "theta": loaded.model.to_dict(),
        "policy": row.policy if row is not None else None,
    }
    return PlainTextResponse(
        json.dumps(body, sort_keys=True),
        media_type="application/json",
        headers={"Content-Disposition": f'attachment; filename="model-{loaded.version_id}.json"'},
    )


def _text_of(file: UploadFile) -> str:
    try:
        return file.file.read().decode("utf-8")
    except UnicodeDecodeError as error:
        raise InvalidInput("the file is not UTF-8 text", field="file") from error


@router.post("/import/jsonl", operation_id="importDialogsJsonl", response_model=ImportResult)
def import_dialogs_jsonl(
    file: UploadFile, principal: Importer, session: SessionDep, runtime: RuntimeDep
) -> ImportResult:
    """Dialogs exported by another instance (dialogs.jsonl), stored as new dialogs."""
    text = _text_of(file)
    return transfer.import_jsonl(session, text.splitlines(), runtime.domain)


@router.post("/import/woz-csv", operation_id="importWozCsv", response_model=ImportResult)
def import_woz_csv(
    file: UploadFile, principal: Importer, session: SessionDep, runtime: RuntimeDep
) -> ImportResult:
    """Plain WoZ logs (dialog, turn, act, user_act, attention, o_more, o_quest[, label,
    robot]), filtered with the active model into ended wizard dialogs."""
    text = _text_of(file)
    loaded = runtime.models.get(session)
    return transfer.import_woz_csv(session, text, loaded, runtime.domain, principal.label)
