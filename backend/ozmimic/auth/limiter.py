"""Failed-login rate limit: a sliding window per username and per client address."""

from __future__ import annotations

import threading
import time
from collections import defaultdict, deque


class LoginRateLimiter:
    """In-process only; behind several replicas each enforces its own window (documented)."""

    def __init__(self, max_failures: int, window_seconds: float) -> None:
        self.max_failures = max_failures
        self.window_seconds = window_seconds
        self._failures: dict[str, deque[float]] = defaultdict(deque)
        self._lock = threading.Lock()

    def _prune(self, key: str, now: float) -> deque[float]:
        stamps = self._failures[key]
        while stamps and now - stamps[0] > self.window_seconds:
            stamps.popleft()
        return stamps

    def retry_after(self, *keys: str) -> float:
        """Seconds until a login may be tried again, 0 when allowed."""
        now = time.monotonic()
        wait = 0.0
        with self._lock:
            for key in keys:
                stamps = self._prune(key, now)
                if len(stamps) >= self.max_failures:
                    wait = max(wait, self.window_seconds - (now - stamps[0]))
        return wait

    def record_failure(self, *keys: str) -> None:
        now = time.monotonic()
        with self._lock:
            for key in keys:
                self._prune(key, now).append(now)

    def reset(self, *keys: str) -> None:
        with self._lock:
            for key in keys:
                self._failures.pop(key, None)
