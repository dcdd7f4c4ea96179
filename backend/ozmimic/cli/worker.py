"""`ozmimic worker`: the retrain scheduler without HTTP."""

from __future__ import annotations

from ozmimic.cli.common import console, load_settings, migrated_runtime


def worker() -> None:
    """Run the retrain scheduler only (no HTTP): after every E dialogs and/or N minutes."""
    import signal
    import threading

    from ozmimic.app.background import run_worker
    from ozmimic.ops.logging import configure_logging

    settings = load_settings()
    configure_logging(settings.log_level, settings.log_format)
    stop = threading.Event()
    for signum in (signal.SIGTERM, signal.SIGINT):
        signal.signal(signum, lambda *_: stop.set())
    with migrated_runtime() as runtime:
        console.print(
            f"worker: retrain every {settings.retrain_every_dialogs or '-'} dialogs / "
            f"{settings.retrain_interval_minutes or '-'} min, H = {settings.retrain_horizon}"
        )
        run_worker(runtime, stop)
