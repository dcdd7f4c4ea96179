"""`python -m ozmimic` runs the CLI (used by tests to start a real server process)."""

from ozmimic.cli import app

app()
