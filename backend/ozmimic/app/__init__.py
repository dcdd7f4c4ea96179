"""The process-wide pieces: the application factory, the runtime, background services."""

from ozmimic.app.factory import build_runtime, create_app

__all__ = ["build_runtime", "create_app"]
