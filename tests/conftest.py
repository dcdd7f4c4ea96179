"""Fixtures for every test: see tests/fixtures/ (databases, in-process app, real server)."""

pytest_plugins = [
    "tests.fixtures.database",
    "tests.fixtures.app",
    "tests.fixtures.live_server",
]
