"""One DBN slice compiled into dense matrices, so a belief update is a few matvecs.

Notation (per slice): X is the joint of all hidden variables of the current slice
(goals, user actions, histories; 576 values for the museum), S the joint of the
variables carried to the next slice (the ones other slices name as ``prev.<name>``;
goals and histories, 48 values), O the joint of the observation variables (24).

- ``transition[a][s, x]`` = Π_{v in X} P(x_v | parents) for summary act a, given the
  previous carried state s: the whole two-slice dynamics in one matrix.
- ``emission[x, o]`` = Π_{v in O} P(o_v | parents(x)).
- ``carry[x, s']`` projects X onto S (0/1), ``marginal_of[x, k]`` onto each hidden
  variable's marginals.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass

import numpy as np

from ozmimic.belief.model import DialogModel
from ozmimic.domain import PREVIOUS_PREFIX, Domain, Variable


@dataclass(frozen=True)
class SliceLayout:
    """Which variables form X, S and O, and how their joints are enumerated (C order)."""

    hidden: tuple[Variable, ...]
    carried: tuple[Variable, ...]
    observed: tuple[Variable, ...]
    action: Variable

    @classmethod
    def of(cls, domain: Domain) -> SliceLayout:
        referenced = {
            p.removeprefix(PREVIOUS_PREFIX)
            for v in domain.variables.values()
            for p in v.parents
            if p.startswith(PREVIOUS_PREFIX)
        }
        hidden = tuple(v for v in domain.variables.values() if v.is_hidden)
        observed = domain.variables_of_kind("observation")
        speech = set(domain.speech_observations)
        # speech observations first: λ is then outer(λ_speech, λ_cues) without reordering
        return cls(
            hidden=hidden,
            carried=tuple(v for v in hidden if v.name in referenced),
            observed=tuple(
                sorted(observed, key=lambda v: (v.name not in speech, observed.index(v)))
            ),
            action=domain.action_variable,
        )

    @property
    def hidden_shape(self) -> tuple[int, ...]:
        return tuple(v.cardinality for v in self.hidden)

    @property
    def carried_shape(self) -> tuple[int, ...]:
        return tuple(v.cardinality for v in self.carried)

    @property
    def observed_shape(self) -> tuple[int, ...]:
        return tuple(v.cardinality for v in self.observed)


def enumerate_joint(shape: tuple[int, ...]) -> np.ndarray:
    """All index tuples of a joint, C order (last variable fastest): (prod(shape), len)."""
    if not shape:
        return np.zeros((1, 0), dtype=np.intp)
    return np.array(list(itertools.product(*(range(n) for n in shape))), dtype=np.intp)


def one_hot_projection(enum: np.ndarray, cards: tuple[int, ...]) -> np.ndarray:
    """(joint size, Σ cards) 0/1 matrix mapping a joint to concatenated marginals."""
    blocks = []
    for column, card in enumerate(cards):
        block = np.zeros((enum.shape[0], card))
        block[np.arange(enum.shape[0]), enum[:, column]] = 1.0
        blocks.append(block)
    return np.concatenate(blocks, axis=1)


class CompiledSlice:
    """Dense matrices of one slice of a `DialogModel` (see the module docstring)."""

    def __init__(self, model: DialogModel) -> None:
        self.model = model
        domain = model.domain
        self.layout = layout = SliceLayout.of(domain)
        self.hidden_index = {v.name: i for i, v in enumerate(layout.hidden)}
        self.carried_index = {v.name: i for i, v in enumerate(layout.carried)}
        self.hidden_enum = enumerate_joint(layout.hidden_shape)
        self.carried_enum = enumerate_joint(layout.carried_shape)
        self.observed_enum = enumerate_joint(layout.observed_shape)
        n_actions = layout.action.cardinality

        # the product over hidden v of P(x_v | parents), for every act a, previous s, current x
        transition = np.ones((n_actions, len(self.carried_enum), len(self.hidden_enum)))
        for var in layout.hidden:
            transition *= self._factor(var, n_actions)
        self.transition = transition

        emission = np.ones((len(self.hidden_enum), len(self.observed_enum)))
        for column, var in enumerate(layout.observed):
            cpd = model.cpds[var.name]
            parent_idx = tuple(self.hidden_enum[:, self.hidden_index[p]] for p in var.parents)
            table = cpd[parent_idx]  # (x, card)
            emission *= table[:, self.observed_enum[:, column]]
        self.emission = emission

        carry = np.zeros((len(self.hidden_enum), len(self.carried_enum)))
        carried_cols = [self.hidden_index[v.name] for v in layout.carried]
        flat = (
            np.ravel_multi_index(
                tuple(self.hidden_enum[:, c] for c in carried_cols), layout.carried_shape
            )
            if carried_cols
            else np.zeros(len(self.hidden_enum), dtype=np.intp)
        )
        carry[np.arange(len(self.hidden_enum)), flat] = 1.0
        self.carry = carry
        self.carried_of_hidden = flat

        self.marginal_of = one_hot_projection(self.hidden_enum, layout.hidden_shape)
        self.carried_marginal_of = one_hot_projection(self.carried_enum, layout.carried_shape)
        self.observed_marginal_of = one_hot_projection(self.observed_enum, layout.observed_shape)
        # Structural zeros: the history rule makes most (u', h') pairs impossible
        # (h' = u' once something was said), so only ~1/4 of X can ever carry mass
        # after an update. Restricting the update to that support is exact and makes
        # every matrix four times smaller.
        self.support = np.flatnonzero(transition.max(axis=(0, 1)) > 0.0)
        self.support_transition = np.ascontiguousarray(transition[:, :, self.support])
        self.support_emission = np.ascontiguousarray(emission[self.support])
        self.support_marginal_of = np.ascontiguousarray(self.marginal_of[self.support])
        self.support_carried = np.ascontiguousarray(flat[self.support])
        self.hidden_size = len(self.hidden_enum)
        self.carried_size = len(self.carried_enum)

    def _factor(self, var: Variable, n_actions: int) -> np.ndarray:
        cpd = self.model.cpds[var.name]
        n_s, n_x = len(self.carried_enum), len(self.hidden_enum)
        index: list[np.ndarray] = []
        for parent in var.parents:
            if parent.startswith(PREVIOUS_PREFIX):
                column = self.carried_index[parent.removeprefix(PREVIOUS_PREFIX)]
                index.append(self.carried_enum[:, column][None, :, None])
            elif parent == self.layout.action.name:
                index.append(np.arange(n_actions)[:, None, None])
            else:
                index.append(self.hidden_enum[:, self.hidden_index[parent]][None, None, :])
        own = self.hidden_enum[:, self.hidden_index[var.name]][None, None, :]
        values = cpd[(*index, own)]
        return np.broadcast_to(values, (n_actions, n_s, n_x))

    def initial_hidden(self) -> np.ndarray:
        """Joint over X before the first turn: the product of the declared initials."""
        joint = np.ones(self.hidden_size)
        for column, var in enumerate(self.layout.hidden):
            joint *= self.model.initial[var.name][self.hidden_enum[:, column]]
        return joint
