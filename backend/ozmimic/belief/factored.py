"""The E-step of EM on the slice factorised into independent chains.

Given the executed act, the slice's dynamics split into chains that share no variable
(for the museum: the interest chain g_more → u_more → h_more and the question chain
g_quest → u_quest → h_quest). The transition is then a Kronecker product
T_a = T¹_a ⊗ T²_a ⊗ …, and a belief over the carried joint kept as a tensor
α(s¹, s², …) is propagated one axis at a time: for the museum 6×10 and 8×14 matrices
instead of one 48×140. Evidence still couples the chains (λ over (o_more, o_quest)
need not factorise), and nothing here assumes the belief factorises: the tensors are
the exact joints, only the matrices are factorised. Exact, and about ten times fewer
flops.

Per turn t with filtered tensor α_{t-1}, likelihood L_t and scaled backward message
b_t(x) = L_t(x) β_t(s(x)) / c_t, the posterior over (s_{t-1}, x_t) is
ξ_t = α_{t-1} ⊗ T_{a_t} ⊙ b_t; the expected family counts of a learnable CPD of chain c
only need its marginal over (s^c, x^c), contracted chain by chain.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from ozmimic.belief.compiled import CompiledSlice, enumerate_joint
from ozmimic.belief.evidence import Evidence, EvidenceEncoder
from ozmimic.belief.model import DialogModel
from ozmimic.belief.tracker import ImpossibleEvidenceError
from ozmimic.domain import PREVIOUS_PREFIX, Variable


def _contract(tensor: np.ndarray, axis: int, matrix: np.ndarray) -> np.ndarray:
    """Multiply axis `axis` (0-based after the row axis) of (n, d…) by (n, d, e) or (d, e)."""
    last = tensor.ndim - 2
    if axis == last:  # the common cases avoid np.moveaxis, whose overhead dominates here
        if tensor.ndim == 3 or matrix.ndim == 2:
            return np.matmul(tensor, matrix)
        rows = np.matmul(tensor.reshape(tensor.shape[0], -1, tensor.shape[-1]), matrix)
        return rows.reshape(*tensor.shape[:-1], matrix.shape[-1])
    if tensor.ndim == 3:  # axis 0 of two chains: (n, d, d1) -> (n, e, d1)
        return np.matmul(np.swapaxes(matrix, -1, -2), tensor)
    moved = np.moveaxis(tensor, 1 + axis, -1)
    shape = moved.shape
    rows = np.matmul(moved.reshape(shape[0], -1, shape[-1]), matrix)
    return np.moveaxis(rows.reshape(*shape[:-1], matrix.shape[-1]), -1, 1 + axis)


def _chain_first(tensor: np.ndarray, axis: int) -> np.ndarray:
    """(n, d_axis, rest) view or copy of a (n, d…) tensor."""
    if axis == 0:
        return tensor.reshape(tensor.shape[0], tensor.shape[1], -1)
    if tensor.ndim == 3:
        return np.swapaxes(tensor, 1, 2)
    moved = np.moveaxis(tensor, 1 + axis, 1)
    return moved.reshape(moved.shape[0], moved.shape[1], -1)


class _Chain:
    """One chain of the slice: its variables, support and transition blocks."""

    def __init__(self, compiled: CompiledSlice, names: set[str]) -> None:
        layout = compiled.layout
        self.hidden = [v for v in layout.hidden if v.name in names]
        self.carried = [v for v in layout.carried if v.name in names]
        self.hidden_enum = enumerate_joint(tuple(v.cardinality for v in self.hidden))
        self.carried_enum = enumerate_joint(tuple(v.cardinality for v in self.carried))
        self.hidden_column = {v.name: i for i, v in enumerate(self.hidden)}
        self.carried_column = {v.name: i for i, v in enumerate(self.carried)}
        self.n_actions = layout.action.cardinality
        self.action = layout.action.name
        model = compiled.model
        full = np.ones((self.n_actions, len(self.carried_enum), len(self.hidden_enum)))
        for var in self.hidden:
            full *= model.cpds[var.name].ravel()[self._cells(var, model, None)]
        self.support = np.flatnonzero(full.max(axis=(0, 1)) > 0.0)
        self.family = {
            v.name: self._cells(v, model, self.support) for v in self.hidden if v.learnable
        }
        clamped = np.ones((self.n_actions, len(self.carried_enum), len(self.support)))
        for var in self.hidden:
            if not var.learnable:
                clamped *= model.cpds[var.name].ravel()[self._cells(var, model, self.support)]
        self.clamped = clamped
        s_of_x = np.ravel_multi_index(
            tuple(self.hidden_enum[self.support, self.hidden_column[v.name]] for v in self.carried),
            tuple(v.cardinality for v in self.carried),
        )
        self.carry = np.zeros((len(self.support), len(self.carried_enum)))
        self.carry[np.arange(len(self.support)), s_of_x] = 1.0
        self.expand = np.ascontiguousarray(self.carry.T)

    def _cells(self, var: Variable, model: DialogModel, support: np.ndarray | None) -> np.ndarray:
        """Flat CPD index of `var` for every (act, s, x) of this chain."""
        hidden = self.hidden_enum if support is None else self.hidden_enum[support]
        shape = (self.n_actions, len(self.carried_enum), len(hidden))
        coords = []
        for parent in (*var.parents, var.name):
            if parent.startswith(PREVIOUS_PREFIX):
                column = self.carried_enum[:, self.carried_column[parent[len(PREVIOUS_PREFIX) :]]]
                coords.append(np.broadcast_to(column[None, :, None], shape))
            elif parent == self.action:
                coords.append(np.broadcast_to(np.arange(self.n_actions)[:, None, None], shape))
            else:
                column = hidden[:, self.hidden_column[parent]]
                coords.append(np.broadcast_to(column[None, None, :], shape))
        return np.ravel_multi_index(tuple(coords), model.cpds[var.name].shape)

    def transition(self, model: DialogModel) -> np.ndarray:
        """(A, S^c, K^c) block of the transition for `model`'s learnable CPDs."""
        result = self.clamped.copy()
        for name, cells in self.family.items():
            result *= model.cpds[name].ravel()[cells]
        return result


class FactoredSlice:
    """The slice split into chains (components of the variable graph without `a`)."""

    def __init__(self, compiled: CompiledSlice) -> None:
        self.compiled = compiled
        layout = compiled.layout
        parent: dict[str, str] = {v.name: v.name for v in layout.hidden}

        def root(name: str) -> str:
            while parent[name] != name:
                name = parent[name]
            return name

        for var in layout.hidden:
            for p in var.parents:
                other = p.removeprefix(PREVIOUS_PREFIX)
                if other in parent:
                    parent[root(var.name)] = root(other)
        groups: dict[str, set[str]] = {}
        for var in layout.hidden:
            groups.setdefault(root(var.name), set()).add(var.name)
        self.chains = [_Chain(compiled, names) for names in groups.values()]
        self.learnable = {name: c for c, chain in enumerate(self.chains) for name in chain.family}

        # where each product-support state sits in the full hidden enumeration
        full_shape = layout.hidden_shape
        position = {v.name: i for i, v in enumerate(layout.hidden)}
        grids = np.meshgrid(*[np.arange(len(ch.support)) for ch in self.chains], indexing="ij")
        values = [np.zeros(grids[0].shape, dtype=np.intp) for _ in layout.hidden]
        for c, chain in enumerate(self.chains):
            states = chain.hidden_enum[chain.support][grids[c]]
            for var in chain.hidden:
                values[position[var.name]] = states[..., chain.hidden_column[var.name]]
        self.full_index = np.ravel_multi_index(tuple(values), full_shape)
        self.support_shape = tuple(len(ch.support) for ch in self.chains)

        # the initial carried joint as a tensor over the chains' carried states
        carried_names = [v.name for v in layout.carried]
        initial = (compiled.initial_hidden() @ compiled.carry).reshape(layout.carried_shape)
        order = [carried_names.index(v.name) for ch in self.chains for v in ch.carried]
        self.initial = np.transpose(initial, order).reshape(
            tuple(len(ch.carried_enum) for ch in self.chains)
        )

    def transitions(self, model: DialogModel) -> list[np.ndarray]:
        return [chain.transition(model) for chain in self.chains]


class FactoredBatch:
    """Dialogs sorted by length (live dialogs of a turn are a prefix), with L_t fixed."""

    def __init__(self, factored: FactoredSlice, dialogs: Sequence[Any]) -> None:
        compiled = factored.compiled
        domain = compiled.model.domain
        encoder = EvidenceEncoder(domain, compiled.layout)
        summary = {act.name: act.summary - 1 for act in domain.system_acts}
        lengths = np.array([len(d.acts) for d in dialogs], dtype=np.intp)
        self.order = np.argsort(-lengths, kind="stable")  # longest first
        self.n = len(dialogs)
        self.t = int(lengths.max()) if self.n else 0
        self.live = [int(np.sum(lengths > t)) for t in range(self.t)]
        self.acts = np.zeros((self.n, self.t), dtype=np.intp)
        lambdas = np.ones((self.t, self.n, encoder.speech_size * encoder.cue_size))
        memo: dict[tuple[object, ...], np.ndarray] = {}
        for row, index in enumerate(self.order):
            dialog = dialogs[index]
            if len(dialog.acts) != len(dialog.evidence):
                raise ValueError(f"dialog {index}: acts and evidence differ in length")
            for t, (act, ev) in enumerate(zip(dialog.acts, dialog.evidence, strict=True)):
                if act not in summary:
                    raise ValueError(f"dialog {index}, turn {t + 1}: unknown system act {act!r}")
                self.acts[row, t] = summary[act]
                key = _memo_key(act, ev)
                if key is None:
                    lambdas[t, row] = encoder.likelihood(ev or Evidence(), act)
                    continue
                if key not in memo:
                    memo[key] = encoder.likelihood(ev or Evidence(), act)
                lambdas[t, row] = memo[key]
        emission = compiled.emission[factored.full_index.ravel()]
        self.likelihood = (lambdas @ emission.T).reshape(self.t, self.n, *factored.support_shape)
        n_actions = compiled.layout.action.cardinality
        self.one_hot = [
            (self.acts[: self.live[t], t][None, :] == np.arange(n_actions)[:, None]).astype(float)
            for t in range(self.t)
        ]


def _memo_key(act: str, evidence: Evidence | None) -> tuple[object, ...] | None:
    """A hashable key for hard evidence (most turns), None when it holds distributions."""
    if evidence is None:
        return (act,)
    if evidence.observations or any(
        isinstance(v, dict) or hasattr(v, "items")
        for v in (evidence.user_act, evidence.o_more, evidence.o_quest)
    ):
        return None
    return (act, evidence.user_act, evidence.attention, evidence.o_more, evidence.o_quest)


def factored_expected_counts(
    factored: FactoredSlice,
    transitions: list[np.ndarray],
    batch: FactoredBatch,
    counts: bool = True,
) -> tuple[float, dict[str, np.ndarray]]:
    """E-step: the data log-likelihood and expected counts of every learnable CPD."""
    chains = factored.chains
    n_chains = len(chains)
    row_blocks: list[list[np.ndarray]] = []  # per turn, per chain: (live, S^c, K^c)
    priors: list[np.ndarray] = []  # α_{t-1} tensors
    partial: list[np.ndarray] = []
    scale = np.ones((batch.t, batch.n))
    alpha = np.broadcast_to(factored.initial, (batch.n, *factored.initial.shape))
    with np.errstate(divide="ignore", invalid="ignore"):
        for t in range(batch.t):
            live = batch.live[t]
            acts = batch.acts[:live, t]
            prior = alpha[:live]
            blocks = [block[acts] for block in transitions]
            predicted = prior
            for c in range(n_chains):
                if c == n_chains - 1:
                    # the prior moved through every chain but the last: what the last
                    # chain's expected counts need, kept for the backward pass
                    partial.append(predicted)
                predicted = _contract(predicted, c, blocks[c])
            joint = predicted * batch.likelihood[t, :live]
            c_t = joint.reshape(live, -1).sum(axis=1)
            scale[t, :live] = c_t
            joint /= c_t.reshape(live, *([1] * n_chains))
            alpha = joint
            for c, chain in enumerate(chains):
                alpha = _contract(alpha, c, chain.carry)
            row_blocks.append(blocks)
            priors.append(prior)
    if not np.all(scale > 0.0):
        t, row = (int(i[0]) for i in np.nonzero(~(scale > 0.0)))
        raise ImpossibleEvidenceError(
            f"dialog {int(batch.order[row])}, turn {t + 1}: the evidence has zero probability "
            "under the model"
        )
    total = float(np.log(scale).sum())
    if not counts:
        return total, {}

    ones = [1] * n_chains
    pair = {
        c: np.zeros((tr.shape[0], tr.shape[1] * tr.shape[2]))
        for c, tr in enumerate(transitions)
        if chains[c].family
    }
    message = np.empty(0)
    for t in reversed(range(batch.t)):
        live = batch.live[t]
        if t == batch.t - 1:
            beta_x = np.ones((live, *factored.support_shape))
        else:
            propagated = message
            for c in range(n_chains):
                propagated = _contract(propagated, c, np.transpose(row_blocks[t + 1][c], (0, 2, 1)))
            for c, chain in enumerate(chains):
                propagated = _contract(propagated, c, chain.expand)
            beta_x = np.ones((live, *factored.support_shape))
            beta_x[: propagated.shape[0]] = propagated
        message = batch.likelihood[t, :live] * beta_x / scale[t, :live].reshape(live, *ones)
        for c in pair:
            if c == n_chains - 1:
                weighted = partial[t]
            else:
                weighted = priors[t]
                for d in range(n_chains):
                    if d != c:
                        weighted = _contract(weighted, d, row_blocks[t][d])
            w = _chain_first(weighted, c)
            b = _chain_first(message, c)
            marginal = np.matmul(w, np.swapaxes(b, 1, 2))  # (live, S^c, K^c)
            pair[c] += batch.one_hot[t] @ marginal.reshape(live, -1)
    result = {}
    for name, c in factored.learnable.items():
        weights = (transitions[c] * pair[c].reshape(transitions[c].shape)).ravel()
        cells = chains[c].family[name]
        size = factored.compiled.model.cpds[name].size
        result[name] = np.bincount(cells.ravel(), weights=weights, minlength=size).reshape(
            factored.compiled.model.cpds[name].shape
        )
    return total, result
