"""EM for the learnable CPDs of the dialog DBN, exact over whole dialogs.

Forward–backward runs on the compiled slice (see `ozmimic.belief.compiled`): the
hidden chain is X_t (the current slice's hidden joint on its support), and consecutive
slices talk only through the carried joint S. With α_{t-1}(s) the filtered carried
joint, b_t(x) = L_t(x) β_t(s(x)) / c_t the scaled backward message and T_a the
slice's transition matrix, the posterior over (s_{t-1}, x_t) is

    ξ_t(s, x) = α_{t-1}(s) T_{a_t}(s, x) b_t(x),

so the expected family counts of every act are T_a ⊙ (A_aᵀ B_a), one matrix product
over all turns (of all dialogs) that executed a. Dialogs are batched with numpy and
padded to the longest; the observation model is clamped, so each turn's likelihood
L_t(x) is computed once.

M-step: θ_new ∝ E[counts] + prior_strength · θ_old. The pseudo-counts keep rows the
data never visit at their current (prior) value; because θ_new is a convex combination
of the plain EM update and θ_old, the log-likelihood still never decreases (it is a
generalised EM) and fixed points are maximum-likelihood points.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Protocol

import numpy as np
from threadpoolctl import threadpool_limits

from ozmimic.belief.compiled import CompiledSlice
from ozmimic.belief.evidence import Evidence, EvidenceEncoder
from ozmimic.belief.model import DialogModel
from ozmimic.belief.tracker import ImpossibleEvidenceError
from ozmimic.domain import PREVIOUS_PREFIX


class DialogLike(Protocol):
    @property
    def acts(self) -> Sequence[str]: ...

    @property
    def evidence(self) -> Sequence[Evidence | None]: ...


@dataclass(frozen=True)
class DialogRecord:
    """The observed part of one dialog: the executed acts and each turn's evidence."""

    acts: Sequence[str]
    evidence: Sequence[Evidence | None]

    def __post_init__(self) -> None:
        if len(self.acts) != len(self.evidence):
            raise ValueError(f"{len(self.acts)} acts but {len(self.evidence)} evidence items")


class _Batch:
    """Dialogs as padded arrays: act indices, per-turn likelihoods, act groups."""

    def __init__(self, compiled: CompiledSlice, dialogs: Sequence[DialogLike]) -> None:
        domain = compiled.model.domain
        encoder = EvidenceEncoder(domain, compiled.layout)
        summary = {act.name: act.summary - 1 for act in domain.system_acts}
        self.n = len(dialogs)
        self.t = max((len(d.acts) for d in dialogs), default=0)
        self.acts = np.full((self.n, self.t), -1, dtype=np.intp)
        lambdas = np.empty((self.t, self.n, encoder.speech_size * encoder.cue_size))
        lambdas[:] = 1.0  # padded turns: no evidence
        memo: dict[tuple[object, ...], np.ndarray] = {}
        for i, dialog in enumerate(dialogs):
            if len(dialog.acts) != len(dialog.evidence):
                raise ValueError(f"dialog {i}: acts and evidence differ in length")
            for t, (act, ev) in enumerate(zip(dialog.acts, dialog.evidence, strict=True)):
                if act not in summary:
                    raise ValueError(f"dialog {i}, turn {t + 1}: unknown system act {act!r}")
                self.acts[i, t] = summary[act]
                key = _memo_key(act, ev)
                if key is None:
                    lambdas[t, i] = encoder.likelihood(ev or Evidence(), act)
                    continue
                if key not in memo:
                    memo[key] = encoder.likelihood(ev or Evidence(), act)
                lambdas[t, i] = memo[key]
        self.likelihood = lambdas @ compiled.support_emission.T
        n_actions = compiled.layout.action.cardinality
        # Per turn the dialogs are sorted by act (padding first), so that every act's
        # rows are one contiguous slice: a few large numpy calls instead of many small.
        self.order: list[np.ndarray] = []
        self.padding: list[int] = []
        self.slices: list[list[tuple[int, int, int]]] = []
        self.sorted_likelihood = np.empty_like(self.likelihood)
        positions: list[list[np.ndarray]] = [[] for _ in range(n_actions)]
        for t in range(self.t):
            order = np.argsort(self.acts[:, t], kind="stable")
            column = self.acts[order, t]
            self.order.append(order)
            self.padding.append(int(np.sum(column < 0)))
            self.sorted_likelihood[t] = self.likelihood[t, order]
            groups = []
            for a in range(n_actions):
                rows = np.flatnonzero(column == a)
                if len(rows):
                    groups.append((a, int(rows[0]), int(rows[-1]) + 1))
                    positions[a].append(t * self.n + rows)
            self.slices.append(groups)
        self.positions = [np.concatenate(p) if p else np.zeros(0, dtype=np.intp) for p in positions]
        # forward[t]: row i of turn t's order is row forward[t][i] of turn t-1's order;
        # backward[t] is the inverse map (turn t-1's rows in turn t's order)
        self.forward: list[np.ndarray] = [np.arange(self.n)]
        self.backward: list[np.ndarray] = [np.arange(self.n)]
        for t in range(1, self.t):
            inverse_previous = np.argsort(self.order[t - 1])
            inverse_current = np.argsort(self.order[t])
            self.forward.append(inverse_previous[self.order[t]])
            self.backward.append(inverse_current[self.order[t - 1]])


class _Structure:
    """What stays fixed during EM: the support, the clamped factors, the family indices."""

    def __init__(self, compiled: CompiledSlice) -> None:
        self.compiled = compiled
        model = compiled.model
        self.learnable = model.learnable
        self.family = _family_index(compiled)
        self.family_cells = {
            name: (index, model.cpds[name].size, model.cpds[name].shape)
            for name, index in self.family.items()
        }
        clamped = np.ones(compiled.support_transition.shape)
        for name, factor in compiled.factors.items():
            if name not in self.family:
                clamped *= factor[:, :, compiled.support]
        self.clamped = clamped
        self.carried = compiled.support_carried
        self.n_carried = compiled.carried_size
        self.carry = np.zeros((len(self.carried), self.n_carried))
        self.carry[np.arange(len(self.carried)), self.carried] = 1.0
        self.initial = compiled.initial_hidden() @ compiled.carry

    def transition(self, model: DialogModel) -> np.ndarray:
        """The support transition (A, S, K) of `model`, rebuilt from its learnable CPDs."""
        result = self.clamped.copy()
        for name, index in self.family.items():
            result *= model.cpds[name].ravel()[index]
        return result


def _memo_key(act: str, evidence: Evidence | None) -> tuple[object, ...] | None:
    """A hashable key for hard evidence (most turns), None when it holds distributions."""
    if evidence is None:
        return (act,)
    if evidence.observations or any(
        isinstance(v, Mapping) for v in (evidence.user_act, evidence.o_more, evidence.o_quest)
    ):
        return None
    return (act, evidence.user_act, evidence.attention, evidence.o_more, evidence.o_quest)


class ParameterLearner:
    """Maximum-likelihood EM for the learnable CPDs (goal and user-action models).

    scikit-learn style: `fit(dialogs, model)` returns self; the result is `model_`
    (a new `DialogModel`, clamped CPDs bit-identical to the input's), the
    log-likelihood of the data under each accepted iterate in `log_likelihood_`
    (non-decreasing; the last entry is that of `model_`), `n_iter_` (E-steps run) and
    `converged_` (relative change of the log-likelihood ≤ tol). Deterministic.

    Convergence is accelerated with SQUAREM (Varadhan & Roland, Scand. J. Stat. 2008):
    from two EM steps r = θ1 − θ0, v = θ2 − θ1 − r it jumps to θ0 − 2αr + α²v and keeps
    the jump only if its likelihood is at least that of θ1, otherwise it takes the
    plain EM step θ2. `accelerate=False` gives plain EM.
    """

    def __init__(
        self,
        max_iter: int = 100,
        tol: float = 1e-6,
        prior_strength: float = 1.0,
        accelerate: bool = True,
    ) -> None:
        self.max_iter = max_iter
        self.tol = tol
        self.prior_strength = prior_strength
        self.accelerate = accelerate

    def fit(self, dialogs: Sequence[DialogLike], model: DialogModel) -> ParameterLearner:
        if self.max_iter < 0 or self.tol < 0 or self.prior_strength < 0:
            raise ValueError("max_iter, tol and prior_strength must be non-negative")
        with threadpool_limits(limits=1, user_api="blas"):
            # the matrices are small: BLAS threads only add contention here
            return self._fit(dialogs, model)

    def _fit(self, dialogs: Sequence[DialogLike], model: DialogModel) -> ParameterLearner:
        structure = _Structure(CompiledSlice(model))
        batch = _Batch(structure.compiled, dialogs)  # clamped observation model: L_t fixed
        e_steps = 0

        def evaluate(candidate: DialogModel) -> tuple[float, dict[str, np.ndarray]]:
            nonlocal e_steps
            e_steps += 1
            return expected_counts(structure, structure.transition(candidate), batch)

        current = model
        ll, counts = evaluate(current)
        history = [ll]
        converged = False
        while e_steps < self.max_iter + 1 and not converged:
            step1 = current.with_cpds(self._maximise(current, counts))
            ll1, counts1 = evaluate(step1)
            converged = self._converged(ll, ll1)
            history.append(ll1)
            if converged or not self.accelerate or e_steps >= self.max_iter + 1:
                current, ll, counts = step1, ll1, counts1
                continue
            step2 = step1.with_cpds(self._maximise(step1, counts1))
            jump = _squarem_jump(current, step1, step2)
            accepted = False
            if jump is not None:
                ll_jump, counts_jump = evaluate(jump)
                if ll_jump >= ll1:
                    current, ll, counts, accepted = jump, ll_jump, counts_jump, True
            if not accepted:
                ll2, counts2 = evaluate(step2)
                current, ll, counts = step2, ll2, counts2
            converged = self._converged(ll1, ll)
            history.append(ll)
        self.model_ = current
        self.log_likelihood_ = history
        self.n_iter_ = e_steps
        self.converged_ = converged
        return self

    def _converged(self, before: float, after: float) -> bool:
        return abs(after - before) <= self.tol * max(abs(after), 1e-300)

    def _maximise(self, model: DialogModel, counts: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
        updates = {}
        for name, expected in counts.items():
            old = model.cpds[name]
            total = expected + self.prior_strength * old
            sums = total.sum(axis=-1, keepdims=True)
            updates[name] = np.where(sums > 0, total / np.where(sums > 0, sums, 1.0), old)
        return updates


def _squarem_jump(start: DialogModel, step1: DialogModel, step2: DialogModel) -> DialogModel | None:
    """The SQUAREM extrapolation (scheme S3), backtracked until every CPD is valid."""
    names = start.learnable
    theta0 = np.concatenate([start.cpds[n].ravel() for n in names])
    theta1 = np.concatenate([step1.cpds[n].ravel() for n in names])
    theta2 = np.concatenate([step2.cpds[n].ravel() for n in names])
    r = theta1 - theta0
    v = theta2 - theta1 - r
    norm_v = float(np.linalg.norm(v))
    if norm_v == 0.0:
        return None
    alpha = min(-float(np.linalg.norm(r)) / norm_v, -1.0)
    positive = theta0 > 0.0  # a parameter set to 0 could never come back under EM
    for _ in range(8):
        theta = theta0 - 2.0 * alpha * r + alpha * alpha * v
        if np.all(theta[positive] > 0.0) and np.all(theta[~positive] == 0.0):
            break
        alpha = (alpha - 1.0) / 2.0  # toward α = −1, which is θ2 itself
    else:
        return None
    if alpha == -1.0:
        return None
    updates, offset = {}, 0
    for name in names:
        shape = start.cpds[name].shape
        size = start.cpds[name].size
        block = theta[offset : offset + size].reshape(shape)
        updates[name] = block / block.sum(axis=-1, keepdims=True)
        offset += size
    return start.with_cpds(updates)


def log_likelihood(model: DialogModel, dialogs: Sequence[DialogLike]) -> float:
    """log P(observations | acts, θ) summed over the dialogs (virtual-evidence scale)."""
    structure = _Structure(CompiledSlice(model))
    batch = _Batch(structure.compiled, dialogs)
    return expected_counts(structure, structure.transition(model), batch, counts=False)[0]


def expected_counts(
    structure: _Structure, transition: np.ndarray, batch: _Batch, counts: bool = True
) -> tuple[float, dict[str, np.ndarray]]:
    """E-step: the data log-likelihood and the expected family counts of the learnable CPDs.

    The recursions run on X directly: with C the 0/1 map X → S, the prediction from a
    filtered x̂_{t-1} is x̂_{t-1} (C T_a) and the backward message b_{t-1} is
    L_{t-1} ⊙ (b_t (C T_a)ᵀ) / c_{t-1}; one matrix per act and turn direction.
    """
    carry = structure.carry
    n, k = batch.n, len(structure.carried)
    lifted = np.matmul(carry, transition)  # (A, K, K): C T_a
    lifted_back = np.ascontiguousarray(np.transpose(lifted, (0, 2, 1)))
    first = structure.initial @ transition  # (A, K): prediction of turn 1

    # forward: x̂_t (rows in turn t's act order), scaling factors c_t
    filtered = np.empty((batch.t, n, k))
    scale = np.ones((batch.t, n))
    with np.errstate(divide="ignore", invalid="ignore"):
        for t in range(batch.t):
            joint, pad = filtered[t], batch.padding[t]
            if t == 0:
                for a, lo, hi in batch.slices[t]:
                    joint[lo:hi] = first[a]
            else:
                previous = filtered[t - 1][batch.forward[t]]
                for a, lo, hi in batch.slices[t]:
                    np.matmul(previous[lo:hi], lifted[a], out=joint[lo:hi])
            live = joint[pad:]
            live *= batch.sorted_likelihood[t, pad:]
            c = live.sum(axis=1)
            scale[t, pad:] = c
            live /= c[:, None]
    if not np.all(scale > 0.0):
        t, row = (int(i[0]) for i in np.nonzero(~(scale > 0.0)))
        raise ImpossibleEvidenceError(
            f"dialog {int(batch.order[t][row])}, turn {t + 1}: the evidence has zero "
            "probability under the model"
        )
    total = float(np.log(scale).sum())
    if not counts:
        return total, {}

    # backward: b_t(x) = L_t(x) β_t(s(x)) / c_t (rows in turn t's act order)
    messages = np.empty((batch.t, n, k))
    if batch.t:
        messages[-1] = batch.sorted_likelihood[-1] / scale[-1][:, None]
    propagated = np.empty((n, k))
    for t in range(batch.t - 1, 0, -1):
        pad = batch.padding[t]
        propagated[:pad] = 1.0  # a dialog that ended at t-1: β = 1
        for a, lo, hi in batch.slices[t]:
            np.matmul(messages[t, lo:hi], lifted_back[a], out=propagated[lo:hi])
        np.multiply(
            batch.sorted_likelihood[t - 1], propagated[batch.backward[t]], out=messages[t - 1]
        )
        messages[t - 1] /= scale[t - 1][:, None]

    # α_{t-1} over S for every turn, in that turn's order
    priors = np.empty((batch.t, n, structure.n_carried))
    if batch.t:
        priors[0] = structure.initial
    for t in range(1, batch.t):
        np.matmul(filtered[t - 1][batch.forward[t]], carry, out=priors[t])
    alpha_flat = priors.reshape(-1, structure.n_carried)
    message_flat = messages.reshape(-1, k)
    pair = np.zeros_like(transition)  # Σ_t ξ_t(s, x) per act
    for a, positions in enumerate(batch.positions):
        if len(positions):
            pair[a] = transition[a] * (alpha_flat[positions].T @ message_flat[positions])
    weights = pair.ravel()
    return total, {
        name: np.bincount(index.ravel(), weights=weights, minlength=size).reshape(shape)
        for name, (index, size, shape) in structure.family_cells.items()
    }


def _family_index(compiled: CompiledSlice) -> dict[str, np.ndarray]:
    """For each learnable CPD, the flat CPD cell of every (act, s, x) triple."""
    model = compiled.model
    layout = compiled.layout
    n_actions = layout.action.cardinality
    hidden_index = {v.name: i for i, v in enumerate(layout.hidden)}
    carried_index = {v.name: i for i, v in enumerate(layout.carried)}
    support_enum = compiled.hidden_enum[compiled.support]
    shape = (n_actions, compiled.carried_size, len(compiled.support))
    result = {}
    for name in model.learnable:
        var = model.domain.variables[name]
        coords = []
        for parent in (*var.parents, name):
            if parent.startswith(PREVIOUS_PREFIX):
                name_prev = parent.removeprefix(PREVIOUS_PREFIX)
                column = compiled.carried_enum[:, carried_index[name_prev]]
                coords.append(np.broadcast_to(column[None, :, None], shape))
            elif parent == layout.action.name:
                coords.append(np.broadcast_to(np.arange(n_actions)[:, None, None], shape))
            else:
                column = support_enum[:, hidden_index[parent]]
                coords.append(np.broadcast_to(column[None, None, :], shape))
        result[name] = np.ravel_multi_index(tuple(coords), model.cpds[name].shape)
    return result
