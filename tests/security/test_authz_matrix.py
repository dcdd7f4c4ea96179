"""Every route × every caller gets exactly the status it should.

Callers: nobody, a revoked token, robot-1 (owner of the target dialog), robot-2 (another
robot), wizard, researcher, admin. The route list comes from the running app's OpenAPI
schema, so a new route without an entry in ROUTES fails `test_every_route_has_an_entry`.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import httpx
from fastapi.routing import APIRoute
from tests.fixtures.app import make_settings
from tests.fixtures.live_server import LiveServer
from tests.security.world import World

from ozmimic.app import create_app
from ozmimic.auth.deps import RequireRole

CALLERS = ("nobody", "revoked", "robot", "other_robot", "wizard", "researcher", "admin")
PEOPLE = frozenset({"wizard", "researcher", "admin"})
READERS = frozenset({"robot", "wizard", "researcher", "admin"})
Request = tuple[str, dict[str, Any]]  # (path, httpx keyword arguments)


@dataclass(frozen=True)
class Entry:
    """Who may call a route, what a successful call answers, and how to build one."""

    allowed: frozenset[str]
    ok: int
    build: Callable[[World], Request]
    public: bool = False
    # Acting on robot-1's dialog: robot-2 is refused even where robots are allowed.
    owned: bool = False
    # Statuses other than `ok` a caller gets for a reason that is not authorisation.
    other: dict[str, int] = field(default_factory=dict)


def fixed(path: str, **kwargs: Any) -> Callable[[World], Request]:
    return lambda _: (path, kwargs)


def on_dialog(make: str, suffix: str = "", **kwargs: Any) -> Callable[[World], Request]:
    def build(world: World) -> Request:
        dialog_id = getattr(world, make)()
        return f"/api/v1/dialogs/{dialog_id}{suffix}", kwargs

    return build


def on_review(make: str, suffix: str = "", **kwargs: Any) -> Callable[[World], Request]:
    def build(world: World) -> Request:
        dialog_id = getattr(world, make)()
        return f"/api/v1/review/dialogs/{dialog_id}{suffix}", kwargs

    return build


def remove_tag(world: World) -> Request:
    dialog_id = world.tagged_dialog("to-remove")
    return f"/api/v1/review/dialogs/{dialog_id}/tags/to-remove", {}


def new_user(world: World) -> Request:
    body = {"username": world.name("person"), "password": "a-long-password", "role": "wizard"}
    return "/api/v1/users", {"json": body}


def promote(world: World) -> Request:
    return f"/api/v1/users/{world.user_id()}", {"json": {"role": "researcher"}}


def delete_person(world: World) -> Request:
    return f"/api/v1/users/{world.user_id()}", {}


def revoke(world: World) -> Request:
    return f"/api/v1/tokens/{world.token_id()}", {}


def csv_upload(name: str, text: str) -> Callable[[World], Request]:
    return fixed("", files={"file": (name, text.encode(), "text/plain")})


ADMIN = frozenset({"admin"})
ROBOT_OR_WIZARD = frozenset({"robot", "wizard", "admin"})
RESEARCHER = frozenset({"researcher", "admin"})
LOGIN = {"json": {"username": "researcher", "password": "researcher-password-for-tests"}}

ROUTES: dict[tuple[str, str], Entry] = {
    ("GET", "/health"): Entry(READERS, 200, fixed("/health"), public=True),
    ("GET", "/ready"): Entry(READERS, 200, fixed("/ready"), public=True),
    ("GET", "/metrics"): Entry(RESEARCHER, 200, fixed("/metrics")),
    ("POST", "/api/v1/auth/login"): Entry(
        READERS, 200, fixed("/api/v1/auth/login", **LOGIN), public=True
    ),
    # Ending a browser session: any authenticated caller (a bearer token just gets 204).
    ("POST", "/api/v1/auth/logout"): Entry(READERS, 204, fixed("/api/v1/auth/logout")),
    ("GET", "/api/v1/auth/me"): Entry(READERS, 200, fixed("/api/v1/auth/me")),
    ("GET", "/api/v1/tokens"): Entry(ADMIN, 200, fixed("/api/v1/tokens")),
    ("POST", "/api/v1/tokens"): Entry(
        ADMIN, 201, fixed("/api/v1/tokens", json={"name": "new", "role": "wizard"})
    ),
    ("DELETE", "/api/v1/tokens/{token_id}"): Entry(ADMIN, 200, revoke),
    ("GET", "/api/v1/users"): Entry(ADMIN, 200, fixed("/api/v1/users")),
    ("POST", "/api/v1/users"): Entry(ADMIN, 201, new_user),
    ("PATCH", "/api/v1/users/{user_id}"): Entry(ADMIN, 200, promote),
    ("DELETE", "/api/v1/users/{user_id}"): Entry(ADMIN, 204, delete_person),
    ("GET", "/api/v1/audit"): Entry(ADMIN, 200, fixed("/api/v1/audit")),
    ("GET", "/api/v1/domain"): Entry(READERS, 200, fixed("/api/v1/domain")),
    ("POST", "/api/v1/dialogs"): Entry(
        ROBOT_OR_WIZARD, 201, fixed("/api/v1/dialogs", json={"robot": "robot-1"}), owned=True
    ),
    # Robots see their own dialogs only (the listing is filtered, not refused).
    ("GET", "/api/v1/dialogs"): Entry(READERS, 200, fixed("/api/v1/dialogs")),
    ("GET", "/api/v1/dialogs/{dialog_id}"): Entry(
        READERS, 200, on_dialog("open_dialog"), owned=True
    ),
    # The label queue: the people who label (robots never do).
    ("GET", "/api/v1/dialogs/unlabeled"): Entry(
        frozenset({"wizard", "researcher", "admin"}), 200, fixed("/api/v1/dialogs/unlabeled")
    ),
    ("GET", "/api/v1/dialogs/{dialog_id}/next-action"): Entry(
        ROBOT_OR_WIZARD, 200, on_dialog("decided_dialog", "/next-action"), owned=True
    ),
    ("POST", "/api/v1/dialogs/{dialog_id}/observations"): Entry(
        frozenset({"robot", "admin"}),
        200,
        on_dialog("decided_dialog", "/observations", json={"turn": 1, "user_act": "affirm"}),
        owned=True,
    ),
    ("POST", "/api/v1/dialogs/{dialog_id}/decisions"): Entry(
        frozenset({"wizard", "admin"}),
        200,
        on_dialog("open_dialog", "/decisions", json={"turn": 1, "action": "present"}),
    ),
    ("PUT", "/api/v1/dialogs/{dialog_id}/turns/{turn}/label"): Entry(
        frozenset({"wizard", "researcher", "admin"}),
        200,
        on_dialog("observed_dialog", "/turns/1/label", json={"label": "present"}),
    ),
    ("PATCH", "/api/v1/dialogs/{dialog_id}"): Entry(
        frozenset({"wizard", "admin"}),
        200,
        on_dialog("open_dialog", json={"mode": "dagger", "beta": 0.5}),
    ),
    ("POST", "/api/v1/dialogs/{dialog_id}/hold"): Entry(
        frozenset({"wizard", "admin"}),
        200,
        on_dialog("supervised_dialog", "/hold", json={"turn": 1}),
    ),
    ("POST", "/api/v1/dialogs/{dialog_id}/end"): Entry(
        ROBOT_OR_WIZARD, 200, on_dialog("open_dialog", "/end", json={"reason": "test"}), owned=True
    ),
    ("GET", "/api/v1/models"): Entry(PEOPLE, 200, fixed("/api/v1/models")),
    ("GET", "/api/v1/models/active"): Entry(PEOPLE, 200, fixed("/api/v1/models/active")),
    ("GET", "/api/v1/models/{version_id}/export"): Entry(
        PEOPLE, 200, fixed("/api/v1/models/1/export")
    ),
    ("POST", "/api/v1/models/{version_id}/activate"): Entry(
        ADMIN, 200, fixed("/api/v1/models/1/activate")
    ),
    # Allowed, but nothing is labelled yet: a clear 409, never a retrain by the wrong role.
    ("POST", "/api/v1/models/retrain"): Entry(
        ADMIN, 409, fixed("/api/v1/models/retrain", json={"activate": False})
    ),
    ("GET", "/api/v1/events"): Entry(PEOPLE, 200, fixed("/api/v1/events")),
    ("GET", "/api/v1/review/dialogs"): Entry(PEOPLE, 200, fixed("/api/v1/review/dialogs")),
    ("GET", "/api/v1/review/dialogs/{dialog_id}"): Entry(PEOPLE, 200, on_review("observed_dialog")),
    ("GET", "/api/v1/review/dialogs/{dialog_id}/counterfactual"): Entry(
        PEOPLE, 200, on_review("observed_dialog", "/counterfactual", params={"teacher": "polite"})
    ),
    ("GET", "/api/v1/review/dialogs/{dialog_id}/history"): Entry(
        PEOPLE, 200, on_review("observed_dialog", "/history")
    ),
    ("PUT", "/api/v1/review/dialogs/{dialog_id}/turns/{turn}/label"): Entry(
        PEOPLE, 200, on_review("observed_dialog", "/turns/1/label", json={"label": "present"})
    ),
    ("PUT", "/api/v1/review/dialogs/{dialog_id}/turns/{turn}/exclusion"): Entry(
        PEOPLE, 200, on_review("observed_dialog", "/turns/1/exclusion", json={"excluded": True})
    ),
    ("PUT", "/api/v1/review/dialogs/{dialog_id}/exclusion"): Entry(
        PEOPLE, 200, on_review("observed_dialog", "/exclusion", json={"excluded": True})
    ),
    ("POST", "/api/v1/review/dialogs/{dialog_id}/tags"): Entry(
        PEOPLE, 200, on_review("observed_dialog", "/tags", json={"tag": "museum"})
    ),
    ("DELETE", "/api/v1/review/dialogs/{dialog_id}/tags/{tag}"): Entry(PEOPLE, 200, remove_tag),
    ("POST", "/api/v1/review/dialogs/{dialog_id}/notes"): Entry(
        PEOPLE, 201, on_review("observed_dialog", "/notes", json={"body": "a note"})
    ),
    ("GET", "/api/v1/review/tags"): Entry(PEOPLE, 200, fixed("/api/v1/review/tags")),
    ("GET", "/api/v1/review/reviewers"): Entry(PEOPLE, 200, fixed("/api/v1/review/reviewers")),
    ("GET", "/api/v1/review/agreement"): Entry(
        PEOPLE,
        200,
        fixed("/api/v1/review/agreement", params={"reviewer_a": "a", "reviewer_b": "b"}),
    ),
    # Allowed; version 1 (hand-crafted) has no policy to score, which is a 409.
    ("GET", "/api/v1/review/metrics/versions/{version_id}"): Entry(
        PEOPLE, 409, fixed("/api/v1/review/metrics/versions/1")
    ),
    ("GET", "/api/v1/review/metrics/compare"): Entry(
        PEOPLE, 409, fixed("/api/v1/review/metrics/compare", params={"a": 1, "b": 1})
    ),
    ("GET", "/api/v1/review/metrics/parameters"): Entry(
        PEOPLE, 200, fixed("/api/v1/review/metrics/parameters")
    ),
    ("GET", "/api/v1/review/metrics/accuracy"): Entry(
        PEOPLE, 200, fixed("/api/v1/review/metrics/accuracy", params={"subset": "museum"})
    ),
    ("GET", "/api/v1/review/metrics/interventions"): Entry(
        PEOPLE, 200, fixed("/api/v1/review/metrics/interventions")
    ),
    ("GET", "/api/v1/review/export/dialogs.jsonl"): Entry(
        PEOPLE, 200, fixed("/api/v1/review/export/dialogs.jsonl")
    ),
    ("GET", "/api/v1/review/export/turns.csv"): Entry(
        PEOPLE, 200, fixed("/api/v1/review/export/turns.csv")
    ),
    ("GET", "/api/v1/review/export/models/{version}.bif"): Entry(
        PEOPLE, 200, fixed("/api/v1/review/export/models/1.bif")
    ),
    ("GET", "/api/v1/review/export/models/{version}.json"): Entry(
        PEOPLE, 200, fixed("/api/v1/review/export/models/1.json")
    ),
    ("POST", "/api/v1/review/import/jsonl"): Entry(
        RESEARCHER,
        200,
        lambda w: ("/api/v1/review/import/jsonl", csv_upload("d.jsonl", "")(w)[1]),
    ),
    ("POST", "/api/v1/review/import/woz-csv"): Entry(
        RESEARCHER,
        200,
        lambda w: (
            "/api/v1/review/import/woz-csv",
            csv_upload("d.csv", "dialog,turn,act,user_act\n")(w)[1],
        ),
    ),
    # Starting a demo visitor starts a simulated robot thread against this server.
    ("POST", "/api/v1/demo/visitors"): Entry(
        PEOPLE, 202, fixed("/api/v1/demo/visitors", json={"user_type": "passive"})
    ),
    ("GET", "/api/v1/demo/visitors"): Entry(PEOPLE, 200, fixed("/api/v1/demo/visitors")),
    # Allowed callers reach the handler: an unknown demo id is their 404.
    ("GET", "/api/v1/demo/visitors/{demo_id}"): Entry(
        PEOPLE, 404, fixed("/api/v1/demo/visitors/0000abcd")
    ),
    ("DELETE", "/api/v1/demo/visitors/{demo_id}"): Entry(
        PEOPLE, 404, fixed("/api/v1/demo/visitors/0000abcd")
    ),
}


def _declared_roles(app: Any) -> dict[tuple[str, str], list[str]]:
    """Roles each route's RequireRole dependencies admit (for a helpful failure message)."""
    from fastapi.routing import iter_route_contexts

    def roles(dependant: Any) -> set[str]:
        found: set[str] = set()
        for dependency in dependant.dependencies:
            if isinstance(dependency.call, RequireRole):
                found |= set(dependency.call.roles)
            found |= roles(dependency)
        return found

    declared = {}
    for context in iter_route_contexts(app.routes):
        route = context.original_route
        if isinstance(route, APIRoute):
            for method in route.methods:
                declared[(method, context.path)] = sorted(roles(route.dependant))
    return declared


def test_every_route_has_an_entry(tmp_path: Any) -> None:
    app = create_app(make_settings(f"sqlite:///{tmp_path / 'unused.db'}"))
    operations = {
        (method.upper(), path) for path, item in app.openapi()["paths"].items() for method in item
    }
    missing = sorted(operations - set(ROUTES))
    declared = _declared_roles(app)
    hints = [f"{m} {p} (its dependencies admit {declared.get((m, p), '?')})" for m, p in missing]
    assert not missing, "add these routes to ROUTES in tests/security/test_authz_matrix.py:\n" + (
        "\n".join(hints)
    )
    stale = sorted(set(ROUTES) - operations)
    assert not stale, f"ROUTES names routes the app no longer has: {stale}"


def expected_status(entry: Entry, caller: str) -> int:
    if entry.public:
        return entry.ok
    if caller in ("nobody", "revoked"):
        return 401
    role = "robot" if caller == "other_robot" else caller
    if role not in entry.allowed:
        return 403
    if caller == "other_robot" and entry.owned:
        return 403
    return entry.other.get(caller, entry.ok)


def _send(http: httpx.Client, method: str, path: str, token: str | None, kwargs: Any) -> int:
    headers = {"Authorization": f"Bearer {token}"} if token else {}
    # A login answers with cookies; they must not turn the next "nobody" into somebody.
    http.cookies.clear()
    if path.endswith("/api/v1/events"):
        with http.stream(method, path, headers=headers, **kwargs) as response:
            return response.status_code
    return http.request(method, path, headers=headers, **kwargs).status_code


def test_every_route_and_caller_gets_exactly_the_expected_status(
    live_server: LiveServer,
) -> None:
    creds = live_server.credentials
    # 300 s: the admin's retrain (EM + model selection) outlasts 30 s on a busy 2-core machine.
    with httpx.Client(base_url=live_server.url, timeout=300) as http:
        world = World(http, creds)
        tokens: dict[str, str | None] = {
            "nobody": None,
            "revoked": world.revoked_token(),
            "robot": creds.robot_token,
            "other_robot": creds.other_robot_token,
            "wizard": creds.wizard_token,
            "researcher": creds.researcher_token,
            "admin": creds.admin_token,
        }
        wrong = []
        for (method, _template), entry in ROUTES.items():
            # Refused callers share one target (a refusal changes nothing, and if it did
            # the status would already be wrong); callers that get through need their own.
            shared = entry.build(world)
            for caller in CALLERS:
                want = expected_status(entry, caller)
                path, kwargs = shared if want in (401, 403) else entry.build(world)
                status = _send(http, method, path, tokens[caller], kwargs)
                if status != want:
                    wrong.append(f"{method} {path} as {caller}: {status}, expected {want}")
    assert not wrong, "\n".join(wrong)


def test_a_cookie_session_has_its_users_role_and_needs_csrf(live_server: LiveServer) -> None:
    creds = live_server.credentials
    for caller, password in (
        ("wizard", creds.wizard_password),
        ("researcher", creds.researcher_password),
    ):
        with httpx.Client(base_url=live_server.url, timeout=120) as http:
            body = {"username": caller, "password": password}
            login = http.post("/api/v1/auth/login", json=body)
            assert login.status_code == 200
            csrf = {"X-CSRF-Token": login.json()["csrf_token"]}
            assert http.get("/api/v1/tokens").status_code == 403
            opened = http.post("/api/v1/dialogs", json={"robot": "robot-1"}, headers=csrf)
            assert opened.status_code == (201 if caller == "wizard" else 403)
            # Without the CSRF header a cookie may read but never change anything.
            assert http.get("/api/v1/dialogs").status_code == 200
            assert http.post("/api/v1/dialogs", json={"robot": "robot-1"}).status_code == 403
