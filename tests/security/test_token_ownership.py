"""Every bearer token belongs to a person or a robot, and a person's tokens die with them:
disabled, deleted or given a lower role, their very next request is refused, warm auth
cache or not, in this process and in another one (a server while the CLI acts)."""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import Any

import httpx
import pytest
from tests.fixtures.app import Api
from tests.fixtures.live_server import LiveServer
from tests.integration.helpers import error_of
from typer.testing import CliRunner

from ozmimic.cli import app as cli_app

PASSWORD = "a-long-enough-password"


def _user(api: Api, username: str, role: str) -> int:
    created = api.admin.post(
        "/api/v1/users", json={"username": username, "password": PASSWORD, "role": role}
    )
    assert created.status_code == 201, created.text
    return int(created.json()["id"])


def _token(api: Api, role: str, user: str | None = None) -> dict[str, Any]:
    body: dict[str, Any] = {"name": f"{role} script", "role": role}
    if user is not None:
        body["user"] = user
    created = api.admin.post("/api/v1/tokens", json=body)
    assert created.status_code == 201, created.text
    return dict(created.json())


def _audit(api: Api, action: str) -> list[dict[str, Any]]:
    return [e for e in api.admin.get("/api/v1/audit").json() if e["action"] == action]


def _login(api: Api, username: str) -> dict[str, str]:
    """Headers carrying the new session's cookie (the client itself keeps no cookie)."""
    login = api.client.post("/api/v1/auth/login", json={"username": username, "password": PASSWORD})
    assert login.status_code == 200, login.text
    session = api.client.cookies["ozmimic_session"]
    api.client.cookies.clear()
    return {"Cookie": f"ozmimic_session={session}"}


def _me(api: Api, token: str) -> int:
    return api.as_(token).get("/api/v1/auth/me").status_code


def test_every_token_is_listed_with_its_owner(api: Api) -> None:
    _user(api, "ada", "wizard")
    mine = _token(api, "researcher")  # made by the admin's token: the admin's
    hers = _token(api, "wizard", user="ada")
    robot = api.admin.post(
        "/api/v1/tokens", json={"name": "kiosk", "role": "robot", "robot": "kiosk-1"}
    ).json()
    assert mine["owner"] == "user:admin" and mine["created_by"] == "admin:admin-token"
    assert hers["owner"] == "user:ada" and hers["user_id"] is not None
    assert robot["owner"] == "robot:kiosk-1" and robot["user_id"] is None
    listed = {t["id"]: t for t in api.admin.get("/api/v1/tokens").json()}
    assert listed[hers["id"]]["owner"] == "user:ada"
    assert listed[robot["id"]]["owner"] == "robot:kiosk-1"
    assert {t["owner"] for t in listed.values()} >= {"user:wizard", "robot:robot-1"}
    [entry] = [e for e in _audit(api, "token.create") if e["target"] == f"token:{hers['id']}"]
    assert entry["detail"] == {"role": "wizard", "owner": "user:ada"}
    # A token acts for its owner: never with a role the owner does not have.
    for body, field in (
        ({"name": "x", "role": "admin", "user": "ada"}, "role"),
        ({"name": "x", "role": "researcher", "user": "ada"}, "role"),
        ({"name": "x", "role": "robot", "robot": "r", "user": "ada"}, "user"),
    ):
        refused = api.admin.post("/api/v1/tokens", json=body)
        assert refused.status_code == 422 and error_of(refused)["field"] == field, body
    nobody = api.admin.post("/api/v1/tokens", json={"name": "x", "role": "wizard", "user": "zed"})
    assert nobody.status_code == 404 and error_of(nobody)["field"] == "user"


def test_disabling_a_user_refuses_their_warm_token_and_session_at_once(api: Api) -> None:
    ada_id = _user(api, "ada", "wizard")
    token = _token(api, "wizard", user="ada")["token"]
    cookies = _login(api, "ada")
    # Warm: the token was just checked, so this process's cache holds it as valid.
    assert _me(api, token) == 200 and _me(api, token) == 200
    assert api.client.get("/api/v1/auth/me", headers=cookies).status_code == 200
    disabled = api.admin.request("PATCH", f"/api/v1/users/{ada_id}", json={"disabled": True})
    assert disabled.status_code == 200, disabled.text
    refused = api.as_(token).get("/api/v1/auth/me")
    assert refused.status_code == 401 and error_of(refused)["error"] == "not_authenticated"
    assert api.client.get("/api/v1/auth/me", headers=cookies).status_code == 401
    [entry] = _audit(api, "user.credentials_revoked")
    assert entry["target"] == "user:ada" and entry["detail"]["why"] == "disabled"
    assert len(entry["detail"]["tokens"]) == 1 and entry["detail"]["sessions"] == 1
    listed = [t for t in api.admin.get("/api/v1/tokens").json() if t["owner"] == "user:ada"]
    assert [t["revoked_at"] is not None for t in listed] == [True]
    # Enabled again, ada logs in anew; the revoked token stays dead.
    api.admin.request("PATCH", f"/api/v1/users/{ada_id}", json={"disabled": False})
    assert _me(api, token) == 401
    assert api.client.get("/api/v1/auth/me", headers=cookies).status_code == 401
    # A disabled person can be given no new token either.
    api.admin.request("PATCH", f"/api/v1/users/{ada_id}", json={"disabled": True})
    again = api.admin.post("/api/v1/tokens", json={"name": "x", "role": "wizard", "user": "ada"})
    assert again.status_code == 422 and error_of(again)["field"] == "user"


def test_a_lower_role_revokes_their_tokens_a_promotion_keeps_them(api: Api) -> None:
    bea_id = _user(api, "bea", "admin")
    admin_token = _token(api, "admin", user="bea")["token"]
    wizard_token = _token(api, "wizard", user="bea")["token"]
    assert _me(api, admin_token) == 200 and _me(api, wizard_token) == 200
    lowered = api.admin.request("PATCH", f"/api/v1/users/{bea_id}", json={"role": "wizard"})
    assert lowered.status_code == 200
    # Both refused at once (the wizard one too: a role change asks for new tokens).
    assert _me(api, admin_token) == 401 and _me(api, wizard_token) == 401
    # An admin token of a demoted admin can no longer reach admin routes at all.
    assert api.as_(admin_token).get("/api/v1/tokens").status_code == 401
    [entry] = _audit(api, "user.credentials_revoked")
    assert entry["detail"]["why"] == "role_changed" and len(entry["detail"]["tokens"]) == 2
    # A promotion takes nothing away: the new wizard token survives becoming admin.
    fresh = _token(api, "wizard", user="bea")["token"]
    assert _me(api, fresh) == 200
    promoted = api.admin.request("PATCH", f"/api/v1/users/{bea_id}", json={"role": "admin"})
    assert promoted.status_code == 200 and _me(api, fresh) == 200
    # Sideways is a change of rights too: wizard -> researcher revokes.
    api.admin.request("PATCH", f"/api/v1/users/{bea_id}", json={"role": "wizard"})
    wizard_again = _token(api, "wizard", user="bea")["token"]
    api.admin.request("PATCH", f"/api/v1/users/{bea_id}", json={"role": "researcher"})
    assert _me(api, wizard_again) == 401


def test_deleting_a_user_refuses_their_token_and_removes_it(api: Api) -> None:
    cyd_id = _user(api, "cyd", "researcher")
    made = _token(api, "researcher", user="cyd")
    cookies = _login(api, "cyd")
    assert _me(api, made["token"]) == 200
    deleted = api.admin.delete(f"/api/v1/users/{cyd_id}")
    assert deleted.status_code == 204, deleted.text
    assert _me(api, made["token"]) == 401
    assert api.client.get("/api/v1/auth/me", headers=cookies).status_code == 401
    assert made["id"] not in {t["id"] for t in api.admin.get("/api/v1/tokens").json()}
    assert "cyd" not in {u["username"] for u in api.admin.get("/api/v1/users").json()}
    [entry] = _audit(api, "user.deleted")
    assert entry["target"] == "user:cyd"
    assert entry["detail"] == {
        "role": "researcher",
        "was_active": True,
        "tokens": [made["id"]],
        "sessions": 1,
    }
    assert api.admin.delete(f"/api/v1/users/{cyd_id}").status_code == 404
    # The last active admin stays.
    admin_id = next(u["id"] for u in api.admin.get("/api/v1/users").json() if u["role"] == "admin")
    last = api.admin.delete(f"/api/v1/users/{admin_id}")
    assert last.status_code == 409 and _me(api, api.credentials.admin_token) == 200


def _cli(database_url: str, monkeypatch: pytest.MonkeyPatch) -> Callable[..., Any]:
    monkeypatch.setenv("OZMIMIC_DATABASE_URL", database_url)
    runner = CliRunner()

    def run(*args: str, code: int = 0) -> Any:
        result = runner.invoke(cli_app, list(args))
        assert result.exit_code == code, result.output
        return result

    return run


def test_cli_lists_disables_and_deletes_users_and_makes_tokens_for_them(
    api: Api, monkeypatch: pytest.MonkeyPatch
) -> None:
    cli = _cli(api.database_url, monkeypatch)
    _user(api, "dee", "wizard")
    made = cli("token", "create", "--user", "dee")
    token = made.stdout.strip().splitlines()[-1]
    assert "belongs to user:dee" in made.output
    me = api.as_(token).get("/api/v1/auth/me").json()
    assert me["role"] == "wizard" and me["name"] == "dee"
    # A person's role needs a person; a robot's token needs none.
    assert (
        "belongs to a person"
        in cli("token", "create", "--role", "wizard", "--name", "x", code=1).output
    )
    assert "give --role" in cli("token", "create", "--name", "x", code=2).output
    cli("token", "create", "--role", "robot", "--robot", "kiosk-9", "--name", "kiosk")
    listing = cli("token", "list").stdout
    assert "user:dee" in listing and "robot:kiosk-9" in listing
    users = cli("user", "list").stdout
    assert "dee" in users and "wizard" in users
    [entry] = [
        e
        for e in _audit(api, "token.create")
        if e["actor"] == "cli" and e["detail"]["owner"] == "user:dee"
    ]
    assert entry["detail"]["role"] == "wizard"

    assert _me(api, token) == 200  # warm
    disabled = cli("user", "disable", "dee")
    assert "revoked 1 token(s)" in disabled.output
    assert _me(api, token) == 401
    [entry] = _audit(api, "user.disabled")
    assert entry["actor"] == "cli" and entry["target"] == "user:dee"
    [revoked] = _audit(api, "user.credentials_revoked")
    assert revoked["actor"] == "cli" and revoked["detail"]["why"] == "disabled"
    assert "disabled" in cli("user", "list").stdout

    cli("user", "delete", "dee", "--yes")
    [entry] = _audit(api, "user.deleted")
    assert entry["actor"] == "cli" and entry["target"] == "user:dee"
    assert "dee" not in {u["username"] for u in api.admin.get("/api/v1/users").json()}
    assert "no user 'dee'" in cli("user", "delete", "dee", "--yes", code=1).output
    assert "last active admin" in cli("user", "delete", "admin", "--yes", code=1).output


@pytest.mark.slow
@pytest.mark.parametrize(
    "backend", ["sqlite", pytest.param("postgres", marks=pytest.mark.postgres)]
)
def test_the_cli_disabling_a_user_stops_their_token_in_a_running_server(
    backend: str,
    live_server_factory: Callable[..., LiveServer],
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """Another process (the CLI) disables the owner while the server's cache holds the
    token as valid: the server refuses it on its next request, not a cache lifetime later."""
    server = live_server_factory(backend, OZMIMIC_AUTH_CACHE_SECONDS="300")
    cli = _cli(server.database_url, monkeypatch)
    headers = {"Authorization": f"Bearer {server.credentials.wizard_token}"}
    with httpx.Client(base_url=server.url, headers=headers, timeout=30) as http:
        for _ in range(3):
            assert http.get("/api/v1/auth/me").status_code == 200
        cli("user", "disable", server.credentials.wizard_username)
        assert http.get("/api/v1/auth/me").status_code == 401
        # And a revocation from the CLI reaches it the same way.
        robot = {"Authorization": f"Bearer {server.credentials.robot_token}"}
        assert http.get("/api/v1/auth/me", headers=robot).status_code == 200
        robot_id = next(
            t["id"]
            for t in http.get(
                "/api/v1/tokens", headers={"Authorization": f"Bearer {server.admin_token}"}
            ).json()
            if t["owner"] == "robot:robot-1"
        )
        cli("token", "revoke", str(robot_id))
        if backend == "sqlite":
            assert http.get("/api/v1/auth/me", headers=robot).status_code == 401
        else:
            # A robot's token stays cached on PostgreSQL: the NOTIFY, a moment after the
            # commit, empties the cache long before its 300 s would have run out.
            assert _refused_within(http, robot, seconds=10)
        assert http.get("/api/v1/auth/me", headers=robot).status_code == 401


def _refused_within(http: httpx.Client, headers: dict[str, str], seconds: float) -> bool:
    deadline = time.monotonic() + seconds
    while time.monotonic() < deadline:
        if http.get("/api/v1/auth/me", headers=headers).status_code == 401:
            return True
        time.sleep(0.02)
    return False
