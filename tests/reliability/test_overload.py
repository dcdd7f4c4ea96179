"""More requests than a server admits: the rest are answered 503 with Retry-After while the
client still waits, never left hanging; RobotClient waits that long and its retry lands
once, when there is room again."""

from __future__ import annotations

import threading
from collections.abc import Callable, Iterator
from concurrent.futures import ThreadPoolExecutor

import httpx
import pytest
from tests.fixtures.live_server import LiveServer

from ozmimic.client import RobotClient

CAPACITY = 2
RETRY_AFTER = 1


def _held_open(server: LiveServer, release: threading.Event) -> Callable[[], int]:
    """A request that stays in progress (its body arrives slowly) until ``release``."""

    def body() -> Iterator[bytes]:
        yield b'{"robot": '
        release.wait(60)
        yield b'"robot-1"}'

    def send() -> int:
        headers = {
            "Authorization": f"Bearer {server.robot_token}",
            "Content-Type": "application/json",
        }
        response = httpx.post(
            f"{server.url}/api/v1/dialogs", content=body(), headers=headers, timeout=60
        )
        return response.status_code

    return send


@pytest.mark.slow
@pytest.mark.parametrize(
    "backend", ["sqlite", pytest.param("postgres", marks=pytest.mark.postgres)]
)
def test_an_overloaded_server_answers_503_with_retry_after_and_the_robot_retries_once(
    backend: str, live_server_factory: Callable[..., LiveServer]
) -> None:
    server = live_server_factory(
        backend,
        OZMIMIC_MAX_IN_FLIGHT=str(CAPACITY),
        OZMIMIC_ADMISSION_WAIT_SECONDS="0.2",
        OZMIMIC_OVERLOAD_RETRY_AFTER_SECONDS=str(RETRY_AFTER),
    )
    robot = {"Authorization": f"Bearer {server.robot_token}"}
    release = threading.Event()
    pool = ThreadPoolExecutor(max_workers=CAPACITY + 1)
    try:
        holders = [pool.submit(_held_open(server, release)) for _ in range(CAPACITY)]
        with httpx.Client(base_url=server.url, headers=robot, timeout=10) as http:
            # Until both holders are in, a probe may still find room; then it cannot.
            for _ in range(200):
                refused = http.get("/api/v1/dialogs")
                if refused.status_code == 503:
                    break
            assert refused.status_code == 503, refused.text
            assert refused.headers["Retry-After"] == str(RETRY_AFTER)
            assert refused.json()["error"] == "overloaded"
            # Many more at once: every one is answered (10 s client timeout), none hangs.
            with ThreadPoolExecutor(max_workers=16) as crowd:
                statuses = list(
                    crowd.map(lambda _: http.get("/api/v1/domain").status_code, range(32))
                )
            assert statuses == [503] * 32
            # What costs nothing while it waits is never refused: health and the long-poll.
            assert http.get("/health").status_code == 200
            assert http.get("/api/v1/dialogs/1/next-action").status_code in (404, 204)

            client = RobotClient(server.url, server.robot_token, retries=5, backoff=0.01)
            opening = pool.submit(client.open_dialog, "robot-1")
            for _ in range(600):  # until its first try was refused (then it sleeps)
                if client.retry_waits or opening.done():
                    break
                threading.Event().wait(0.05)
            release.set()
            dialog = opening.result(timeout=60)
            # It waited what the server asked, not its own 10 ms backoff.
            assert client.retry_waits and client.retry_waits[0] >= RETRY_AFTER
            assert [h.result(timeout=60) for h in holders] == [201] * CAPACITY
            # Room again: the same client's next request is served at once.
            assert client.dialog(dialog.id).robot == "robot-1"
            opened = http.get("/api/v1/dialogs", params={"limit": 100}).json()
            # Two held-open requests and the robot's: its retry stored nothing twice.
            assert (
                sorted(d["id"] for d in opened) == sorted({d["id"] for d in opened})
                and len(opened) == CAPACITY + 1
            )
            client.close()
    finally:
        release.set()
        pool.shutdown(wait=True)
