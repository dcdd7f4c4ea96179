"""Operations: health/readiness/metrics endpoints, request ids and JSON logs, backups."""

from ozmimic.ops.logging import configure_logging, current_request_id
from ozmimic.ops.middleware import ObservabilityMiddleware

__all__ = ["ObservabilityMiddleware", "configure_logging", "current_request_id"]
