"""SQLAlchemy tables, one file per table. Import this package to register them all."""

# Registers the workbench's indexes on the dialogs and turns tables.
from ozmimic.orm import review_indexes  # noqa: F401
from ozmimic.orm.active_model import ActiveModel
from ozmimic.orm.annotation_event import AnnotationEvent
from ozmimic.orm.api_token import ApiToken
from ozmimic.orm.audit_entry import AuditEntry
from ozmimic.orm.dialog import Dialog
from ozmimic.orm.dialog_note import DialogNote
from ozmimic.orm.dialog_tag import DialogTag
from ozmimic.orm.idempotency_key import IdempotencyKey
from ozmimic.orm.model_version import ModelVersion
from ozmimic.orm.turn import Turn
from ozmimic.orm.user import User
from ozmimic.orm.web_session import WebSession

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
