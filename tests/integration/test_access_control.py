"""Who may do what: passwords, sessions + CSRF, hashed tokens, roles, robot ownership."""

from __future__ import annotations

import hashlib

from sqlalchemy import select
from tests.fixtures.app import Api
from tests.integration.helpers import error_of
from typer.testing import CliRunner

from ozmimic.cli import app as cli_app
from ozmimic.db import make_engine, make_sessionmaker
from ozmimic.orm import ApiToken, User


def _login(api: Api, username: str, password: str) -> str:
    response = api.client.post(
        "/api/v1/auth/login", json={"username": username, "password": password}
    )
    assert response.status_code == 200, response.text
    return str(response.json()["csrf_token"])


def test_health_is_open_and_everything_else_needs_credentials(api: Api) -> None:
    assert api.client.get("/health").status_code == 200
    for method, path in [
        ("GET", "/api/v1/auth/me"),
        ("GET", "/api/v1/domain"),
        ("GET", "/api/v1/dialogs"),
        ("POST", "/api/v1/dialogs"),
        ("GET", "/api/v1/models"),
        ("GET", "/api/v1/events"),
        ("GET", "/api/v1/tokens"),
        ("POST", "/api/v1/models/retrain"),
    ]:
        response = api.client.request(method, path, json={})
        assert response.status_code == 401, (method, path, response.status_code)
        assert error_of(response)["error"] == "not_authenticated"


def test_cookie_login_needs_csrf_header_for_changes_and_logout_ends_it(api: Api) -> None:
    creds = api.credentials
    csrf = _login(api, creds.wizard_username, creds.wizard_password)
    set_cookie = api.client.cookies
    assert set_cookie.get("ozmimic_session") and set_cookie.get("ozmimic_csrf") == csrf
    me = api.client.get("/api/v1/auth/me").json()
    assert me == {"kind": "user", "name": "wizard", "role": "wizard", "robot": None}
    body = {"robot": "robot-1"}
    missing = api.client.post("/api/v1/dialogs", json=body)
    assert missing.status_code == 403 and error_of(missing)["field"] == "X-CSRF-Token"
    forged = api.client.post("/api/v1/dialogs", json=body, headers={"X-CSRF-Token": "f" * 64})
    assert forged.status_code == 403
    ok = api.client.post("/api/v1/dialogs", json=body, headers={"X-CSRF-Token": csrf})
    assert ok.status_code == 201
    assert api.client.post("/api/v1/auth/logout", headers={"X-CSRF-Token": csrf}).status_code == 204
    assert api.client.get("/api/v1/auth/me").status_code == 401


def test_session_cookie_is_httponly_and_samesite(api: Api) -> None:
    creds = api.credentials
    response = api.client.post(
        "/api/v1/auth/login",
        json={"username": creds.wizard_username, "password": creds.wizard_password},
    )
    cookies = [v for k, v in response.headers.multi_items() if k == "set-cookie"]
    session = next(c for c in cookies if c.startswith("ozmimic_session="))
    csrf = next(c for c in cookies if c.startswith("ozmimic_csrf="))
    assert "HttpOnly" in session and "SameSite=strict" in session
    assert "HttpOnly" not in csrf  # the console's script must read it


def test_wrong_password_is_401_and_failed_logins_are_rate_limited(api: Api) -> None:
    body = {"username": "wizard", "password": "not-the-password"}
    statuses = [api.client.post("/api/v1/auth/login", json=body).status_code for _ in range(5)]
    assert statuses == [401] * 5
    limited = api.client.post("/api/v1/auth/login", json=body)
    assert limited.status_code == 429 and int(limited.headers["Retry-After"]) >= 1
    # Even the right password waits until the window passes.
    right = {"username": "wizard", "password": api.credentials.wizard_password}
    assert api.client.post("/api/v1/auth/login", json=right).status_code == 429
    audit = api.admin.get("/api/v1/audit").json()
    assert sum(e["action"] == "login.failed" for e in audit) == 5


def test_passwords_are_argon2_and_tokens_are_stored_as_sha256(api: Api) -> None:
    engine = make_engine(api.database_url)
    with make_sessionmaker(engine)() as session:
        wizard = session.scalar(select(User).where(User.username == "wizard"))
        hashes = set(session.scalars(select(ApiToken.token_hash)))
    engine.dispose()
    assert wizard is not None and wizard.password_hash.startswith("$argon2")
    assert api.credentials.wizard_password not in wizard.password_hash
    robot = api.credentials.robot_token
    assert hashlib.sha256(robot.encode()).hexdigest() in hashes
    assert robot not in hashes


def test_tokens_can_be_listed_and_revoked(api: Api) -> None:
    created = api.admin.post(
        "/api/v1/tokens", json={"name": "kiosk", "role": "robot", "robot": "kiosk-1"}
    )
    assert created.status_code == 201
    token, token_id = created.json()["token"], created.json()["id"]
    kiosk = api.as_(token)
    assert kiosk.get("/api/v1/auth/me").json()["robot"] == "kiosk-1"
    listed = api.admin.get("/api/v1/tokens").json()
    entry = next(t for t in listed if t["id"] == token_id)
    assert "token" not in entry and token.startswith(entry["prefix"])
    assert api.admin.delete(f"/api/v1/tokens/{token_id}").json()["revoked_at"] is not None
    revoked = kiosk.get("/api/v1/auth/me")
    assert revoked.status_code == 401 and "revoked" in revoked.json()["message"]
    unbound = api.admin.post("/api/v1/tokens", json={"name": "x", "role": "robot"})
    assert unbound.status_code == 422 and error_of(unbound)["field"] == "robot"


def test_roles_are_enforced(api: Api) -> None:
    researcher = api.as_(api.credentials.researcher_token)
    dialog = api.robot.post("/api/v1/dialogs", json={"robot": "robot-1"}).json()
    url = f"/api/v1/dialogs/{dialog['id']}"
    decision = {"turn": 1, "action": "present"}
    assert researcher.post(f"{url}/decisions", json=decision).status_code == 403
    assert api.robot.post(f"{url}/decisions", json=decision).status_code == 403
    assert api.wizard.post(f"{url}/observations", json={"turn": 1}).status_code == 403
    assert api.wizard.get("/api/v1/tokens").status_code == 403
    assert api.wizard.post("/api/v1/models/retrain", json={}).status_code == 403
    assert api.robot.get("/api/v1/models").status_code == 403
    assert researcher.get(url).status_code == 200
    assert api.admin.post(f"{url}/decisions", json=decision).status_code == 200


def test_robot_tokens_act_only_on_their_own_dialogs(api: Api) -> None:
    other = api.as_(api.credentials.other_robot_token)
    impersonation = other.post("/api/v1/dialogs", json={"robot": "robot-1"})
    assert impersonation.status_code == 403 and error_of(impersonation)["field"] == "robot"
    dialog = api.robot.post("/api/v1/dialogs", json={"robot": "robot-1"}).json()
    url = f"/api/v1/dialogs/{dialog['id']}"
    api.wizard.post(f"{url}/decisions", json={"turn": 1, "action": "present"})
    assert other.get(f"{url}/next-action").status_code == 403
    assert other.post(f"{url}/observations", json={"turn": 1}).status_code == 403
    assert other.get(url).status_code == 403
    assert other.post(f"{url}/end").status_code == 403
    assert other.get("/api/v1/dialogs").json() == []
    assert api.robot.post(f"{url}/observations", json={"turn": 1}).status_code == 200


def test_admin_user_management_and_no_default_password(api: Api) -> None:
    created = api.admin.post(
        "/api/v1/users", json={"username": "ada", "password": "short", "role": "wizard"}
    )
    assert created.status_code == 422 and error_of(created)["field"] == "password"
    created = api.admin.post(
        "/api/v1/users", json={"username": "ada", "password": "long-enough-pw", "role": "wizard"}
    )
    assert created.status_code == 201
    again = api.admin.post(
        "/api/v1/users", json={"username": "ada", "password": "long-enough-pw", "role": "wizard"}
    )
    assert again.status_code == 409
    assert _login(api, "ada", "long-enough-pw")


def test_serve_refuses_non_loopback_without_admin_password(monkeypatch: object) -> None:
    import pytest

    patch = pytest.MonkeyPatch()
    try:
        patch.delenv("OZMIMIC_ADMIN_PASSWORD", raising=False)
        result = CliRunner().invoke(cli_app, ["serve", "--host", "0.0.0.0", "--port", "9"])
    finally:
        patch.undo()
    assert result.exit_code == 2
    assert "OZMIMIC_ADMIN_PASSWORD" in result.output


def test_a_token_revoked_by_another_process_stops_working_within_the_cache_ttl(
    database_url: str,
) -> None:
    """Revoked straight in the database (as another replica would): this process's cache,
    refreshed ahead of expiry while the token is in use, must not keep it alive."""
    import time

    from fastapi.testclient import TestClient
    from tests.fixtures.app import make_settings
    from tests.fixtures.seeding import seed_accounts

    from ozmimic.app import create_app
    from ozmimic.auth import security
    from ozmimic.db.base import utcnow

    ttl = 0.6
    credentials = seed_accounts(database_url)
    settings = make_settings(database_url, auth_cache_seconds=ttl)
    headers = {"Authorization": f"Bearer {credentials.robot_token}"}
    with TestClient(create_app(settings)) as client:
        assert client.get("/api/v1/auth/me", headers=headers).status_code == 200
        engine = make_engine(database_url)
        try:
            with make_sessionmaker(engine).begin() as session:
                digest = security.token_digest(credentials.robot_token)
                token = session.scalars(select(ApiToken).where(ApiToken.token_hash == digest)).one()
                token.revoked_at = utcnow()
        finally:
            engine.dispose()
        revoked_at = time.monotonic()
        seen: list[tuple[float, int]] = []
        while time.monotonic() - revoked_at < 3 * ttl:
            started = time.monotonic() - revoked_at
            seen.append((started, client.get("/api/v1/auth/me", headers=headers).status_code))
            time.sleep(ttl / 10)
        # An answer is never older than the ttl: every request sent a ttl after the
        # revocation is refused (and, once refused, the token stays refused).
        assert all(status == 401 for started, status in seen if started >= ttl), seen
        first_refusal = next(i for i, (_, status) in enumerate(seen) if status == 401)
        assert all(status == 401 for _, status in seen[first_refusal:]), seen
