"""Role changes (API and CLI) and deletions leave audit entries with old and new values."""

from __future__ import annotations

from typing import Any

import pytest
from tests.fixtures.app import Api
from tests.integration.helpers import error_of
from tests.integration.review_helpers import REVIEW, record_dialogs, researcher
from typer.testing import CliRunner

from ozmimic.cli import app as cli_app


def _user_id(api: Api, username: str) -> int:
    users = api.admin.get("/api/v1/users").json()
    return int(next(u["id"] for u in users if u["username"] == username))


def _audit(api: Api, action: str) -> list[dict[str, Any]]:
    entries = api.admin.get("/api/v1/audit").json()
    return [e for e in entries if e["action"] == action]


def test_admin_changes_a_role_and_the_audit_log_has_old_and_new(api: Api) -> None:
    wizard_id = _user_id(api, "wizard")
    url = f"/api/v1/users/{wizard_id}"
    changed = api.admin.request("PATCH", url, json={"role": "researcher"})
    assert changed.status_code == 200, changed.text
    assert changed.json()["role"] == "researcher" and changed.json()["is_active"] is True
    [entry] = _audit(api, "user.role_changed")
    assert entry["target"] == "user:wizard"
    assert entry["detail"] == {"old": "wizard", "new": "researcher"}
    assert entry["actor"].endswith("admin-token") and entry["at"]
    # The same role again is no change and no new entry.
    assert api.admin.request("PATCH", url, json={"role": "researcher"}).status_code == 200
    assert len(_audit(api, "user.role_changed")) == 1
    # The new role takes effect at the next login.
    login = {"username": "wizard", "password": api.credentials.wizard_password}
    me = api.client.post("/api/v1/auth/login", json=login).json()["user"]
    assert me["role"] == "researcher"


def test_a_disabled_user_cannot_log_in_and_is_audited(api: Api) -> None:
    url = f"/api/v1/users/{_user_id(api, 'researcher')}"
    assert api.admin.request("PATCH", url, json={"disabled": True}).json()["is_active"] is False
    [entry] = _audit(api, "user.disabled")
    assert entry["detail"] == {"old": True, "new": False}
    login = {"username": "researcher", "password": api.credentials.researcher_password}
    assert api.client.post("/api/v1/auth/login", json=login).status_code == 401


@pytest.mark.parametrize("caller", ["wizard", "researcher", "robot"])
def test_only_an_admin_changes_roles(api: Api, caller: str) -> None:
    token = getattr(api.credentials, f"{caller}_token")
    url = f"/api/v1/users/{_user_id(api, 'wizard')}"
    refused = api.as_(token).request("PATCH", url, json={"role": "admin"})
    assert refused.status_code == 403
    assert _audit(api, "user.role_changed") == []
    users = {u["username"]: u for u in api.admin.get("/api/v1/users").json()}
    assert users["wizard"]["role"] == "wizard"


def test_bad_role_changes_are_422_404_or_409_never_500(api: Api) -> None:
    url = f"/api/v1/users/{_user_id(api, 'wizard')}"
    for body in ({"role": "robot"}, {"role": "king"}, {"disabled": "perhaps"}, {"x": 1}):
        response = api.admin.request("PATCH", url, json=body)
        assert response.status_code == 422, (body, response.text)
        assert error_of(response)["error"]
    missing = api.admin.request("PATCH", "/api/v1/users/999999", json={"role": "admin"})
    assert missing.status_code == 404 and error_of(missing)["field"] == "user_id"
    huge = api.admin.request("PATCH", f"/api/v1/users/{2**70}", json={"role": "admin"})
    assert huge.status_code in (404, 422)
    # The only admin account cannot demote or disable itself out of existence.
    admin_url = f"/api/v1/users/{_user_id(api, 'admin')}"
    for body in ({"role": "wizard"}, {"disabled": True}):
        last = api.admin.request("PATCH", admin_url, json=body)
        assert last.status_code == 409, last.text
    assert _audit(api, "user.role_changed") == [] and _audit(api, "user.disabled") == []


def test_cli_set_role_uses_the_same_audited_service(
    api: Api, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setenv("OZMIMIC_DATABASE_URL", api.database_url)
    result = CliRunner().invoke(cli_app, ["user", "set-role", "researcher", "--role", "admin"])
    assert result.exit_code == 0, result.output
    [entry] = _audit(api, "user.role_changed")
    assert entry["actor"] == "cli" and entry["target"] == "user:researcher"
    assert entry["detail"] == {"old": "researcher", "new": "admin"}
    bad = CliRunner().invoke(cli_app, ["user", "set-role", "researcher", "--role", "robot"])
    assert bad.exit_code == 1 and "role must be one of" in bad.output
    nobody = CliRunner().invoke(cli_app, ["user", "set-role", "nobody", "--role", "admin"])
    assert nobody.exit_code == 1


def test_tag_removal_and_token_revocation_are_audited(api: Api) -> None:
    [dialog_id] = record_dialogs(api, 1)
    url = f"{REVIEW}/dialogs/{dialog_id}/tags"
    reviewer = researcher(api)
    assert reviewer.post(url, json={"tag": "user:chatter"}).status_code == 200
    assert reviewer.delete(f"{url}/user:chatter").json() == []
    [entry] = _audit(api, "review.tag_removed")
    assert entry["target"] == f"dialog:{dialog_id}"
    assert entry["detail"] == {"old": "user:chatter", "new": None}
    assert entry["actor"].endswith("researcher-token")

    token = api.admin.post("/api/v1/tokens", json={"name": "spare", "role": "wizard"}).json()
    assert api.admin.delete(f"/api/v1/tokens/{token['id']}").status_code == 200
    [revoked] = _audit(api, "token.revoke")
    assert revoked["target"] == f"token:{token['id']}"
