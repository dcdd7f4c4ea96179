"""SQLAlchemy tables, one file per table. Import this package to register them all."""

# Registers the workbench's indexes on the dialogs and turns tables.
from ozmimic.models import review_indexes  # noqa: F401
from ozmimic.models.active_model import ActiveModel
from ozmimic.models.annotation_event import AnnotationEvent
from ozmimic.models.api_token import ApiToken
from ozmimic.models.audit_entry import AuditEntry
from ozmimic.models.dialog import Dialog
from ozmimic.models.dialog_note import DialogNote
from ozmimic.models.dialog_tag import DialogTag
from ozmimic.models.idempotency_key import IdempotencyKey
from ozmimic.models.model_version import ModelVersion
from ozmimic.models.turn import Turn
from ozmimic.models.user import User
from ozmimic.models.web_session import WebSession

__all__ = [
    "ActiveModel",
    "AnnotationEvent",
    "ApiToken",
    "AuditEntry",
    "Dialog",
    "DialogNote",
    "DialogTag",
    "IdempotencyKey",
    "ModelVersion",
    "Turn",
    "User",
    "WebSession",
]
