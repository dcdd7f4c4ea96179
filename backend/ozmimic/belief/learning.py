"""EM for the learnable CPDs of the dialog DBN, exact over whole dialogs.

The E-step is exact forward–backward over each whole dialog (not per-turn slices),
batched with numpy across dialogs and run on the slice factorised into independent
chains (see `ozmimic.belief.factored`). The observation model is clamped, so each
turn's likelihood is computed once per fit.

Two priors for the M-step (`prior=`):

- ``"current"`` (default): θ_new ∝ E[counts] + prior_strength · θ_old. The pseudo-counts
  keep rows the data never visit at their current value; because θ_new is a convex
  combination of the plain EM update and θ_old, the log-likelihood still never decreases
  (a generalised EM) and fixed points are maximum-likelihood points. The prior moves
  with the iterates, so after many iterations nothing of the starting model is left in
  a row the data do visit, however rarely.
- ``"anchored"``: a Dirichlet prior centred on a fixed model θ_A (the `anchor`, by
  default the starting model): θ_new ∝ E[counts] + prior_strength · θ_A, i.e. MAP-EM for
  the prior Π_rows Dir(prior_strength · θ_A + 1). Each row is a weighted average of what
  the data say and θ_A, the data's weight its expected number of visits N:
  (N θ_ML + s θ_A) / (N + s). Rows the data never visit stay at θ_A *exactly*, rows
  seen a handful of times stay near it, rows seen hundreds of times follow the data.
  The objective is the log-posterior (log-likelihood + Σ s θ_A log θ), which never
  decreases; the log-likelihood alone may.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Protocol

import numpy as np
from threadpoolctl import threadpool_limits

from ozmimic.belief.compiled import CompiledSlice
from ozmimic.belief.evidence import Evidence
from ozmimic.belief.factored import FactoredBatch, FactoredSlice, factored_expected_counts
from ozmimic.belief.model import DialogModel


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


class ParameterLearner:
    """Maximum-likelihood EM for the learnable CPDs (goal and user-action models).

    scikit-learn style: `fit(dialogs, model)` returns self; the result is `model_`
    (a new `DialogModel`, clamped CPDs bit-identical to the input's), the
    log-likelihood of the data under each accepted iterate in `log_likelihood_`
    (non-decreasing; the last entry is that of `model_`), `n_iter_` (E-steps run) and
    `converged_` (relative change of the objective ≤ tol), and `objective_`, what EM
    maximises per accepted iterate: the log-likelihood, plus the log-prior under
    ``prior="anchored"`` (non-decreasing). Deterministic.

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
        prior: str = "current",
    ) -> None:
        self.max_iter = max_iter
        self.tol = tol
        self.prior_strength = prior_strength
        self.accelerate = accelerate
        self.prior = prior

    def fit(
        self,
        dialogs: Sequence[DialogLike],
        model: DialogModel,
        anchor: DialogModel | None = None,
    ) -> ParameterLearner:
        """EM from `model`; `anchor` centres the ``"anchored"`` prior (default: `model`)."""
        if self.max_iter < 0 or self.tol < 0 or self.prior_strength < 0:
            raise ValueError("max_iter, tol and prior_strength must be non-negative")
        if self.prior not in PRIORS:
            raise ValueError(f"prior must be one of {PRIORS}, not {self.prior!r}")
        if anchor is not None and anchor.domain.name != model.domain.name:
            raise ValueError("the anchor must be a model of the same domain")
        with threadpool_limits(limits=1, user_api="blas"):
            # the matrices are small: BLAS threads only add contention here
            return self._fit(dialogs, model, anchor if anchor is not None else model)

    def _fit(
        self, dialogs: Sequence[DialogLike], model: DialogModel, anchor: DialogModel
    ) -> ParameterLearner:
        factored = FactoredSlice(CompiledSlice(model))
        batch = FactoredBatch(factored, dialogs)  # clamped observation model: L_t fixed
        e_steps = 0
        pseudo = (
            {n: self.prior_strength * anchor.cpds[n] for n in model.learnable}
            if self.prior == "anchored"
            else None
        )

        def evaluate(candidate: DialogModel) -> tuple[float, float, dict[str, np.ndarray]]:
            nonlocal e_steps
            e_steps += 1
            ll, counts = factored_expected_counts(factored, factored.transitions(candidate), batch)
            return ll, ll + _log_prior(candidate, pseudo), counts

        current = model
        ll, obj, counts = evaluate(current)
        history, objective = [ll], [obj]
        converged = False
        while e_steps < self.max_iter + 1 and not converged:
            step1 = current.with_cpds(self._maximise(current, counts, pseudo))
            ll1, obj1, counts1 = evaluate(step1)
            converged = self._converged(obj, obj1)
            history.append(ll1)
            objective.append(obj1)
            if converged or not self.accelerate or e_steps >= self.max_iter + 1:
                current, ll, obj, counts = step1, ll1, obj1, counts1
                continue
            step2 = step1.with_cpds(self._maximise(step1, counts1, pseudo))
            jump = _squarem_jump(current, step1, step2)
            accepted = False
            if jump is not None:
                ll_jump, obj_jump, counts_jump = evaluate(jump)
                if obj_jump >= obj1:
                    current, ll, obj, counts = jump, ll_jump, obj_jump, counts_jump
                    accepted = True
            if not accepted:
                ll2, obj2, counts2 = evaluate(step2)
                current, ll, obj, counts = step2, ll2, obj2, counts2
            converged = self._converged(obj1, obj)
            history.append(ll)
            objective.append(obj)
        self.model_ = current
        self.log_likelihood_ = history
        self.objective_ = objective
        self.n_iter_ = e_steps
        self.converged_ = converged
        return self

    def _converged(self, before: float, after: float) -> bool:
        return abs(after - before) <= self.tol * max(abs(after), 1e-300)

    def _maximise(
        self,
        model: DialogModel,
        counts: dict[str, np.ndarray],
        pseudo: dict[str, np.ndarray] | None,
    ) -> dict[str, np.ndarray]:
        updates = {}
        for name, expected in counts.items():
            old = model.cpds[name]
            total = expected + (self.prior_strength * old if pseudo is None else pseudo[name])
            sums = total.sum(axis=-1, keepdims=True)
            updates[name] = np.where(sums > 0, total / np.where(sums > 0, sums, 1.0), old)
        return updates


PRIORS = ("current", "anchored")


def _log_prior(model: DialogModel, pseudo: dict[str, np.ndarray] | None) -> float:
    """Σ pseudo · log θ over the learnable CPDs (the Dirichlet log-density up to a
    constant); 0 without an anchored prior. Entries without pseudo-counts add nothing."""
    if pseudo is None:
        return 0.0
    total = 0.0
    for name, alpha in pseudo.items():
        theta = model.cpds[name]
        mask = alpha > 0
        with np.errstate(divide="ignore"):
            total += float(np.sum(alpha[mask] * np.log(theta[mask])))
    return total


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
    factored = FactoredSlice(CompiledSlice(model))
    batch = FactoredBatch(factored, dialogs)
    with threadpool_limits(limits=1, user_api="blas"):
        return factored_expected_counts(factored, factored.transitions(model), batch, counts=False)[
            0
        ]
