"""The exact belief filter of the dialog DBN and its feature vector φ."""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from functools import cached_property
from typing import Any

import numpy as np

from ozmimic.belief.compiled import CompiledSlice
from ozmimic.belief.evidence import Evidence, EvidenceEncoder
from ozmimic.belief.model import DialogModel

STATE_VERSION = 1


class ImpossibleEvidenceError(ValueError):
    """The evidence has zero likelihood under the model and the belief (nothing explains it)."""


@dataclass(frozen=True, eq=False)
class BeliefState:
    """What a dialog carries from one turn to the next (small and JSON-able).

    `joint` is the exact posterior over the carried variables of the current slice
    (goals and histories; 48 numbers for the museum). `prior`, `act` and `likelihood`
    are the inputs of the last update, kept so that `BeliefTracker.posterior` can
    recompute the last posterior exactly in another process.
    """

    turn: int
    joint: np.ndarray
    act: str | None = None
    prior: np.ndarray | None = None
    likelihood: np.ndarray | None = None

    def to_dict(self) -> dict[str, Any]:
        return {
            "version": STATE_VERSION,
            "turn": self.turn,
            "act": self.act,
            "joint": self.joint.tolist(),
            "prior": None if self.prior is None else self.prior.tolist(),
            "likelihood": None if self.likelihood is None else self.likelihood.tolist(),
        }

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> BeliefState:
        if data.get("version") != STATE_VERSION:
            raise ValueError(f"unknown belief state version {data.get('version')!r}")

        def array(key: str) -> np.ndarray | None:
            value = data.get(key)
            return None if value is None else np.asarray(value, dtype=float)

        joint = array("joint")
        if joint is None:
            raise ValueError("belief state without a joint")
        return cls(
            turn=int(data["turn"]),
            joint=joint,
            act=data.get("act"),
            prior=array("prior"),
            likelihood=array("likelihood"),
        )

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, BeliefState):
            return NotImplemented
        return self.to_dict() == other.to_dict()

    __hash__ = None  # type: ignore[assignment]


class Posterior:
    """The belief after a turn: marginals, the paper's feature vector φ, the evidence's
    log-likelihood.

    `marginals` has every hidden and observation variable of the current slice (g', u',
    h', o') under its plain name and "a" over the dialog acts (one-hot of the act just
    executed; all zeros at b_0). `prior_marginals` are P(g), P(h) before the update.
    """

    def __init__(
        self,
        tracker: BeliefTracker,
        turn: int,
        act: str | None,
        features: np.ndarray,
        log_likelihood: float,
    ) -> None:
        self._tracker = tracker
        self.turn = turn
        self.act = act
        self.features = features
        self.log_likelihood = log_likelihood

    @property
    def feature_names(self) -> list[str]:
        return self._tracker.feature_names

    @property
    def model(self) -> DialogModel:
        """The θ this belief was computed under."""
        return self._tracker.model

    @cached_property
    def marginals(self) -> dict[str, dict[str, float]]:
        result: dict[str, dict[str, float]] = {}
        for name, (start, states) in self._tracker.current_slots.items():
            result[name] = {s: float(self.features[start + i]) for i, s in enumerate(states)}
        return result

    @cached_property
    def prior_marginals(self) -> dict[str, dict[str, float]]:
        result: dict[str, dict[str, float]] = {}
        for name, (start, states) in self._tracker.prior_slots.items():
            result[name] = {s: float(self.features[start + i]) for i, s in enumerate(states)}
        return result

    def probability(self, variable: str, state: str) -> float:
        return self.marginals[variable][state]

    def __repr__(self) -> str:
        goals = {n: round(m.get("true", 0.0), 3) for n, m in self.marginals.items() if "true" in m}
        return f"Posterior(turn={self.turn}, act={self.act!r}, P(true)={goals})"


class BeliefTracker:
    """Exact filtering in the dialog DBN with hard, soft and missing observations.

    Why exact: the paper inserts last turn's marginals P(g), P(h) as separate evidence
    into the next slice. That loses the correlation between goal and history (after
    the user said "more", g_more and h_more are correlated) and between the two goal
    chains: soft evidence over the *user act*, e.g. an ASR n-best [request_more 0.6,
    ask_on-topic 0.4], is a likelihood over (o_more, o_quest) pairs that does not
    factorise, so the chains become dependent. This tracker carries the exact joint
    over all carried variables (goals and histories; 48 values for the museum) and
    computes, per turn, the exact joint over the current slice:

        P(x' | e_1..t) ∝ Σ_s P(s | e_1..t-1) T_a'(s, x') · Σ_o P(o | x') λ(o)

    with T_a' the product of the slice's CPDs for the executed summary act and λ the
    virtual evidence. Nothing is approximated; the result equals variable elimination
    on the unrolled network (the tests check it against pgmpy to 1e-9).
    """

    def __init__(self, model: DialogModel) -> None:
        self.model = model
        self.domain = domain = model.domain
        self.compiled = compiled = CompiledSlice(model)
        self.encoder = EvidenceEncoder(domain, compiled.layout)
        layout = compiled.layout
        self._summary_index = {act.name: act.summary - 1 for act in domain.system_acts}
        self._act_position = {name: i for i, name in enumerate(domain.system_act_names)}
        self._n_acts = len(domain.system_act_names)

        # φ layout: [P(a), P(g), P(h), P(g'), P(u'), P(h'), P(o')]
        names: list[str] = [f"a={act}" for act in domain.system_act_names]
        self.prior_slots: dict[str, tuple[int, tuple[str, ...]]] = {}
        self.current_slots: dict[str, tuple[int, tuple[str, ...]]] = {
            "a": (0, domain.system_act_names)
        }
        kinds = ("goal", "user_action", "history")
        by_kind = {kind: [v for v in layout.hidden if v.kind == kind] for kind in kinds}
        carried_names = [v.name for v in layout.carried]
        carried_offsets = np.cumsum([0, *[v.cardinality for v in layout.carried]])
        prior_perm: list[int] = []
        for var in (*by_kind["goal"], *by_kind["history"]):
            if var.name not in carried_names:
                continue
            self.prior_slots[var.name] = (len(names), var.states)
            names.extend(f"{var.name}={s}" for s in var.states)
            start = int(carried_offsets[carried_names.index(var.name)])
            prior_perm.extend(range(start, start + var.cardinality))
        self._f_current = len(names)
        hidden_names = [v.name for v in layout.hidden]
        hidden_offsets = np.cumsum([0, *[v.cardinality for v in layout.hidden]])
        current_perm: list[int] = []
        for var in (*by_kind["goal"], *by_kind["user_action"], *by_kind["history"]):
            self.current_slots[var.name] = (len(names), var.states)
            names.extend(f"{var.name}'={s}" for s in var.states)
            start = int(hidden_offsets[hidden_names.index(var.name)])
            current_perm.extend(range(start, start + var.cardinality))
        self._f_observed = len(names)
        for var in layout.observed:
            self.current_slots[var.name] = (len(names), var.states)
            names.extend(f"{var.name}'={s}" for s in var.states)
        self.feature_names: list[str] = names
        self._n_features = len(names)

        # The reordering into φ's layout is folded into the projection matrices.
        self._prior_projection = np.ascontiguousarray(compiled.carried_marginal_of[:, prior_perm])
        self._current_projection = np.ascontiguousarray(compiled.marginal_of[:, current_perm])
        self._observed_marginal_of = compiled.observed_marginal_of
        self._emission = compiled.emission
        self._carried_of_hidden = compiled.carried_of_hidden
        self._n_carried = compiled.carried_size

        # The update works on the support of X only (see CompiledSlice.support).
        self._k = len(compiled.support)
        self._k_obs = self._k + compiled.emission.shape[1]
        self._step_matrix = [
            np.ascontiguousarray(
                np.concatenate([m, m @ compiled.support_emission, self._prior_projection], axis=1)
            )
            for m in compiled.support_transition
        ]
        self._emission_support = compiled.support_emission
        self._current_support = np.ascontiguousarray(compiled.support_marginal_of[:, current_perm])
        self._carried_support = compiled.support_carried

        # b_0: the user actions (not carried) take their declared initial distribution
        uncarried = np.ones(compiled.hidden_size)
        for column, var in enumerate(layout.hidden):
            if var.name not in carried_names:
                uncarried *= model.initial[var.name][compiled.hidden_enum[:, column]]
        self._uncarried_initial = uncarried

    # --- public API -------------------------------------------------------------------
    @property
    def n_features(self) -> int:
        return len(self.feature_names)

    def initial_state(self) -> BeliefState:
        joint = self.compiled.initial_hidden() @ self.compiled.carry
        return BeliefState(turn=0, joint=joint)

    def posterior(self, state: BeliefState) -> Posterior:
        """The posterior of a state; for a state from `update`, the one it returned."""
        self._check(state)
        if state.act is None or state.prior is None or state.likelihood is None:
            return self._initial_posterior(state)
        _, post = self._step(state.prior, state.act, state.likelihood, state.turn)
        return post

    def update(
        self, state: BeliefState, act: str, evidence: Evidence | None = None
    ) -> tuple[BeliefState, Posterior]:
        """b_t = update(b_{t-1}, a_t, o_t): the state after executing `act` and observing."""
        if act not in self._summary_index:
            raise ValueError(f"unknown system act {act!r} for domain {self.domain.name!r}")
        self._check(state)
        lam = self.encoder.likelihood(evidence or Evidence(), act)
        joint, post = self._step(state.joint, act, lam, state.turn + 1)
        return (
            BeliefState(
                turn=state.turn + 1, joint=joint, act=act, prior=state.joint, likelihood=lam
            ),
            post,
        )

    def filter(self, acts: list[str], evidence: list[Evidence | None]) -> list[Posterior]:
        """Posteriors b_0 … b_T of a whole dialog."""
        if len(acts) != len(evidence):
            raise ValueError(f"{len(acts)} acts but {len(evidence)} evidence items")
        state = self.initial_state()
        result = [self.posterior(state)]
        for act, ev in zip(acts, evidence, strict=True):
            state, post = self.update(state, act, ev)
            result.append(post)
        return result

    def _check(self, state: BeliefState) -> None:
        if state.joint.shape != (self._n_carried,):
            raise ValueError(
                f"belief state has {state.joint.size} carried values; domain "
                f"{self.domain.name!r} needs {self._n_carried} (a state of another domain?)"
            )

    # --- the update -------------------------------------------------------------------
    def _step(
        self, prior: np.ndarray, act: str, lam: np.ndarray, turn: int
    ) -> tuple[np.ndarray, Posterior]:
        # one matvec gives the predicted joint over the support of X, the predicted
        # observation joint and the prior marginals P(g), P(h)
        extended = prior @ self._step_matrix[self._summary_index[act]]
        predicted = extended[: self._k]
        joint = predicted * (self._emission_support @ lam)
        total = float(joint.sum())
        if not total > 0.0:
            raise ImpossibleEvidenceError(
                f"turn {turn}: the evidence after {act!r} has zero probability under the "
                "model and the current belief (check the observation values and the CPDs)"
            )
        joint /= total
        observed = lam * extended[self._k : self._k_obs]
        observed /= total
        features = np.empty(self._n_features)
        features[: self._n_acts] = 0.0
        features[self._act_position[act]] = 1.0
        features[self._n_acts : self._f_current] = extended[self._k_obs :]
        features[self._f_current : self._f_observed] = joint @ self._current_support
        features[self._f_observed :] = observed @ self._observed_marginal_of
        carried = np.bincount(self._carried_support, weights=joint, minlength=self._n_carried)
        return carried, Posterior(self, turn, act, features, math.log(total))

    def _initial_posterior(self, state: BeliefState) -> Posterior:
        hidden = state.joint[self._carried_of_hidden] * self._uncarried_initial
        features = np.concatenate(
            (
                np.zeros(self._n_acts),
                state.joint @ self._prior_projection,
                hidden @ self._current_projection,
                (hidden @ self._emission) @ self._observed_marginal_of,
            )
        )
        return Posterior(self, state.turn, None, features, 0.0)
