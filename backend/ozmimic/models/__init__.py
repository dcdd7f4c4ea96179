"""SQLAlchemy tables, one file per table. Import this package to register them all."""

from ozmimic.models.active_model import ActiveModel
from ozmimic.models.api_token import ApiToken
from ozmimic.models.audit_entry import AuditEntry
from ozmimic.models.dialog import Dialog
from ozmimic.models.idempotency_key import IdempotencyKey
from ozmimic.models.model_version import ModelVersion
from ozmimic.models.turn import Turn
from ozmimic.models.user import User
from ozmimic.models.web_session import WebSession

__all__ = [
    "ActiveModel",
    "ApiToken",
    "AuditEntry",
    "Dialog",
    "IdempotencyKey",
    "ModelVersion",
    "Turn",
    "User",
    "WebSession",
]
