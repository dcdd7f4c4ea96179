"""The active model (θ, tracker, policy) cached in-process and swapped atomically.

``get`` asks the database which version is active (one primary-key read). The turn loop
uses ``current``, which answers from the cache: activations made in this process mark it
stale when they commit, and the active-model watcher polls the pointer (twice a second by
default), so a version activated by another process serves turns here within a second.
"""

from __future__ import annotations

import logging
import threading
from dataclasses import dataclass
from typing import Any

from sqlalchemy.orm import Session, sessionmaker

from ozmimic.domain import Domain
from ozmimic.errors import Unavailable
from ozmimic.orm import ModelVersion
from ozmimic.registry.repository import ModelVersionRepository

log = logging.getLogger("ozmimic")


@dataclass(frozen=True)
class LoadedModel:
    """An immutable bundle: replacing the reference is the atomic swap."""

    version_id: int
    model: Any  # ozmimic.belief.DialogModel
    tracker: Any  # ozmimic.belief.BeliefTracker
    policy: Any | None  # ozmimic.policy.ImitationPolicy
    # β for dagger dialogs opened without one: the retrain's β schedule (None: default).
    dagger_beta: float | None = None

    def suggest(self, features: Any, k: int = 3) -> dict[str, Any] | None:
        """The policy's suggestion for φ(b), or None while no policy is trained."""
        if self.policy is None:
            return None
        ranking = [(str(act), float(p)) for act, p in self.policy.rank(features, k=k)]
        if not ranking:
            return None
        return {
            "action": ranking[0][0],
            "confidence": ranking[0][1],
            "ranking": [{"action": act, "p": p} for act, p in ranking],
        }


def build_loaded_model(version: ModelVersion, domain: Domain) -> LoadedModel:
    from ozmimic.belief import BeliefTracker, DialogModel

    model = DialogModel.from_dict(version.theta, domain)
    policy = None
    if version.policy:
        from ozmimic.policy import ImitationPolicy

        policy = ImitationPolicy.from_dict(version.policy)
    return LoadedModel(version.id, model, BeliefTracker(model), policy, version.dagger_beta)


class ActiveModelCache:
    """Thread-safe cache of the active version; at most one load at a time."""

    def __init__(self, domain: Domain) -> None:
        self.domain = domain
        self._current: LoadedModel | None = None
        self._stale = True
        self._by_id: dict[int, LoadedModel] = {}
        self._lock = threading.Lock()

    def peek(self) -> LoadedModel | None:
        return self._current

    def current(self, session: Session) -> LoadedModel:
        """The active version without a database read, unless nothing trustworthy is cached."""
        current = self._current
        if current is not None and not self._stale:
            return current
        return self.get(session)

    def mark_stale(self) -> None:
        """The pointer changed here: the next ``current`` reads it again."""
        self._stale = True

    def reload(self, sessions: sessionmaker[Session]) -> None:
        """An activation committed in this thread: load the new version now, here.

        On SQLite the turn loop's writes run on the event loop; the first turn after the
        activation should find the version loaded, not build it there (several ms).
        """
        self.mark_stale()
        try:
            with sessions() as session:
                self.get(session)
        except Exception:  # the next turn loads it instead; the activation has committed
            log.exception("loading the newly activated model version failed")

    def get(self, session: Session) -> LoadedModel:
        repository = ModelVersionRepository(session)
        self._stale = False  # cleared before the read: a change during it marks it again
        active_id = repository.active_id()
        if active_id is None:
            self._stale = True
            raise Unavailable("no model version is active; run `ozmimic db upgrade` and serve")
        current = self._current
        if current is not None and current.version_id == active_id:
            return current
        loaded = self.version(session, active_id)
        self._current = loaded
        return loaded

    def version(self, session: Session, version_id: int) -> LoadedModel:
        with self._lock:
            cached = self._by_id.get(version_id)
            if cached is not None:
                return cached
            row = ModelVersionRepository(session).get(version_id)
            if row is None:
                raise Unavailable(f"model version {version_id} is missing")
            loaded = build_loaded_model(row, self.domain)
            # Keep a few recent versions only: they are small, but retraining never stops.
            if len(self._by_id) >= 4:
                self._by_id.pop(next(iter(self._by_id)))
            self._by_id[version_id] = loaded
            return loaded
