"""A small typed client for robots and scripts (sync, httpx).

    >>> robot = RobotClient("http://127.0.0.1:8000", token)        # doctest: +SKIP
    >>> dialog = robot.open_dialog("robot-1")                        # doctest: +SKIP
    >>> action = robot.next_action(dialog.id, wait=10)              # doctest: +SKIP
    >>> result = robot.observe(dialog.id, action.turn, user_act="affirm")  # doctest: +SKIP

Writes carry an ``Idempotency-Key``; transport errors and 503s are retried with the same
key, so a retry after a timeout or a server restart never stores a turn twice. A retry
waits at least what the server's ``Retry-After`` asks (an overloaded server answers 503
``overloaded`` with it; nothing of that request ran, so it is retried whatever its method).
"""

from __future__ import annotations

import email.utils
import time
import uuid
from typing import Any, TypeVar

import httpx
from pydantic import BaseModel

from ozmimic.dialogs.codec import stored_observation, wire_observation
from ozmimic.dialogs.schemas import (
    DecisionResult,
    DialogDetail,
    DialogOut,
    NextAction,
    ObservationResult,
)

__all__ = ["ApiError", "OzmimicClient", "RobotClient", "WizardClient"]

Model = TypeVar("Model", bound=BaseModel)
RETRYABLE_STATUS = {502, 503, 504}
# A server asking for longer than this is treated as asking for this (then the retries end).
MAX_RETRY_AFTER_SECONDS = 60.0


def retry_after_seconds(response: httpx.Response) -> float | None:
    """The wait a response's ``Retry-After`` asks for (seconds or an HTTP date), if any."""
    value = response.headers.get("retry-after")
    if value is None:
        return None
    try:
        seconds = float(value)
    except ValueError:
        try:
            moment = email.utils.parsedate_to_datetime(value)
        except (TypeError, ValueError):
            return None
        seconds = moment.timestamp() - time.time()
    return min(max(seconds, 0.0), MAX_RETRY_AFTER_SECONDS)


def _not_processed(response: httpx.Response) -> bool:
    """An overload refusal: the request never ran, so even a plain POST may be sent again."""
    if response.status_code != 503:
        return False
    try:
        return bool(response.json().get("error") == "overloaded")
    except (ValueError, AttributeError):
        return False


class ApiError(Exception):
    """The server answered with an error; ``body`` is its JSON (``message``, ``field``…)."""

    def __init__(self, status_code: int, body: dict[str, Any]) -> None:
        self.status_code = status_code
        self.body = body
        self.message = str(body.get("message") or body.get("detail") or body)
        super().__init__(f"{status_code}: {self.message}")


class OzmimicClient:
    """Shared plumbing: bearer auth, JSON errors, retries with stable idempotency keys."""

    def __init__(
        self,
        base_url: str,
        token: str,
        *,
        timeout: float = 30.0,
        retries: int = 5,
        backoff: float = 0.2,
        transport: httpx.BaseTransport | None = None,
    ) -> None:
        self.retries = retries
        self.backoff = backoff
        # Seconds slept before each retry, oldest first (what a caller may log or check).
        self.retry_waits: list[float] = []
        self.http = httpx.Client(
            base_url=base_url.rstrip("/"),
            headers={"Authorization": f"Bearer {token}"},
            timeout=timeout,
            transport=transport,
        )

    def close(self) -> None:
        self.http.close()

    def __enter__(self: Any) -> Any:
        return self

    def __exit__(self, *_: object) -> None:
        self.close()

    def request(
        self,
        method: str,
        path: str,
        *,
        json: Any = None,
        params: dict[str, Any] | None = None,
        idempotent: bool = False,
        timeout: float | None = None,
    ) -> httpx.Response:
        headers = {"Idempotency-Key": uuid.uuid4().hex} if idempotent else {}
        retry_allowed = idempotent or method == "GET"
        for attempt in range(self.retries + 1):
            wait = self.backoff * (2**attempt)
            try:
                response = self.http.request(
                    method,
                    path,
                    json=json,
                    params=params,
                    headers=headers,
                    timeout=timeout if timeout is not None else httpx.USE_CLIENT_DEFAULT,
                )
            except httpx.TransportError:
                if not retry_allowed or attempt == self.retries:
                    raise
            else:
                if response.status_code not in RETRYABLE_STATUS:
                    break
                if not (retry_allowed or _not_processed(response)) or attempt == self.retries:
                    break
                wait = max(wait, retry_after_seconds(response) or 0.0)
            self.retry_waits.append(wait)
            time.sleep(wait)
        if response.status_code >= 400:
            try:
                body = response.json()
            except ValueError:
                body = {"message": response.text}
            raise ApiError(
                response.status_code, body if isinstance(body, dict) else {"detail": body}
            )
        return response

    def _model(self, model: type[Model], response: httpx.Response) -> Model:
        return model.model_validate(response.json())

    def dialog(self, dialog_id: int) -> DialogDetail:
        return self._model(DialogDetail, self.request("GET", f"/api/v1/dialogs/{dialog_id}"))

    def end(self, dialog_id: int, reason: str | None = None) -> DialogOut:
        response = self.request("POST", f"/api/v1/dialogs/{dialog_id}/end", json={"reason": reason})
        return self._model(DialogOut, response)


class RobotClient(OzmimicClient):
    """What a robot does: open a dialog, poll for the act, report what it observed."""

    def open_dialog(
        self,
        robot: str,
        mode: str = "wizard",
        *,
        beta: float | None = None,
        exhibit: str | None = None,
        metadata: dict[str, Any] | None = None,
    ) -> DialogOut:
        body: dict[str, Any] = {"robot": robot, "mode": mode, "metadata": metadata or {}}
        if beta is not None:
            body["beta"] = beta
        if exhibit is not None:
            body["exhibit"] = exhibit
        response = self.request("POST", "/api/v1/dialogs", json=body, idempotent=True)
        return self._model(DialogOut, response)

    def next_action(self, dialog_id: int, wait: float = 0.0) -> NextAction | None:
        """The current turn's act, or None if still undecided after `wait` seconds."""
        response = self.request(
            "GET",
            f"/api/v1/dialogs/{dialog_id}/next-action",
            params={"wait": wait},
            timeout=wait + 10.0,
        )
        if response.status_code == 204:
            return None
        return self._model(NextAction, response)

    def observe(
        self,
        dialog_id: int,
        turn: int,
        *,
        user_act: str | dict[str, float] | None = None,
        attention: bool | float | None = None,
        o_more: str | dict[str, float] | None = None,
        o_quest: str | dict[str, float] | None = None,
        transcript: str | None = None,
    ) -> ObservationResult:
        """Report o_t; ``transcript`` (what the recogniser heard, as text) is shown to the
        wizard and exported, never used as evidence."""
        observed = stored_observation(
            user_act=user_act, attention=attention, o_more=o_more, o_quest=o_quest
        )
        body = wire_observation(turn, observed)
        if transcript is not None:
            body["transcript"] = transcript
        response = self.request(
            "POST", f"/api/v1/dialogs/{dialog_id}/observations", json=body, idempotent=True
        )
        return self._model(ObservationResult, response)


class WizardClient(OzmimicClient):
    """A scripted wizard (or a researcher's script) with a wizard/admin token."""

    def decide(
        self, dialog_id: int, turn: int, action: str, speech_act: str | None = None
    ) -> DecisionResult:
        body: dict[str, Any] = {"turn": turn, "action": action}
        if speech_act is not None:
            body["speech_act"] = speech_act
        response = self.request(
            "POST", f"/api/v1/dialogs/{dialog_id}/decisions", json=body, idempotent=True
        )
        return self._model(DecisionResult, response)

    def label(self, dialog_id: int, turn: int, label: str | None, reason: str | None = None) -> Any:
        return self.request(
            "PUT",
            f"/api/v1/dialogs/{dialog_id}/turns/{turn}/label",
            json={"label": label, "reason": reason},
        ).json()

    def retrain(self, horizon: int | None = None, activate: bool = True) -> dict[str, Any]:
        body: dict[str, Any] = {"activate": activate}
        if horizon is not None:
            body["horizon"] = horizon
        result: dict[str, Any] = self.request(
            "POST", "/api/v1/models/retrain", json=body, timeout=600.0
        ).json()
        return result

    def create_token(self, name: str, role: str, robot: str | None = None) -> str:
        body = {"name": name, "role": role, "robot": robot}
        token: str = self.request("POST", "/api/v1/tokens", json=body).json()["token"]
        return token
