"""The dialog DBN as pgmpy objects: two-slice network, BIF export, and an inference oracle.

pgmpy is the reference for correctness: `PgmpySliceOracle` answers the same query as
one `BeliefTracker` update with pgmpy's own exact inference, with the exact joint
prior over the carried variables as one root variable (`prev`, one state per joint
value) and deterministic children, and the evidence likelihood λ as an auxiliary
binary child of the observation nodes (virtual evidence, P(evidence=1 | o) ∝ λ(o))
observed at 1.
"""

from __future__ import annotations

import logging
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from ozmimic.belief.compiled import CompiledSlice
from ozmimic.belief.model import DialogModel, pgmpy_node_name
from ozmimic.domain import PREVIOUS_PREFIX

PRIOR_NODE = "prev"
EVIDENCE_NODE = "evidence"


def _quiet_pgmpy() -> None:
    # pgmpy logs a warning for every replaced CPD; the oracle replaces them per query.
    logging.getLogger("pgmpy").setLevel(logging.ERROR)


def _tabular(spec: dict[str, Any]) -> Any:
    from pgmpy.factors.discrete import TabularCPD

    return TabularCPD(
        variable=spec["variable"],
        variable_card=spec["variable_card"],
        values=spec["values"],
        evidence=spec["parents"] or None,
        evidence_card=spec["evidence_card"] or None,
        state_names=spec["state_names"],
    )


def _root(name: str, states: Sequence[str], probabilities: np.ndarray) -> Any:
    from pgmpy.factors.discrete import TabularCPD

    return TabularCPD(
        variable=name,
        variable_card=len(states),
        values=np.asarray(probabilities, dtype=float).reshape(-1, 1).tolist(),
        state_names={name: list(states)},
    )


def slice_cpds(model: DialogModel) -> list[Any]:
    """The slice's `TabularCPD`s (previous-slice parents named ``<name>_prev``)."""
    return [_tabular(spec) for spec in model.tabular_cpds()]


def two_slice_network(model: DialogModel) -> Any:
    """`DiscreteBayesianNetwork` of one slice whose previous-slice parents are roots.

    The roots get the domain's initial distributions and the action node a uniform
    one, so the network passes `check_model()` and is a complete BN for other tools.
    """
    from pgmpy.models import DiscreteBayesianNetwork

    _quiet_pgmpy()
    domain = model.domain
    cpds = slice_cpds(model)
    edges = [
        (pgmpy_node_name(parent), name)
        for name, var in domain.variables.items()
        for parent in var.parents
    ]
    network = DiscreteBayesianNetwork(edges)
    action = domain.action_variable
    network.add_node(action.name)
    roots = [_root(action.name, action.states, np.full(action.cardinality, 1 / action.cardinality))]
    for parent in sorted({p for v in domain.variables.values() for p in v.parents}):
        if parent.startswith(PREVIOUS_PREFIX):
            var = domain.variables[parent.removeprefix(PREVIOUS_PREFIX)]
            assert var.initial is not None
            roots.append(_root(pgmpy_node_name(parent), var.states, model.initial[var.name]))
    network.add_cpds(*cpds, *roots)
    network.check_model()
    return network


def write_bif(model: DialogModel, path: str | Path) -> None:
    """Write `two_slice_network(model)` as BIF (pgmpy's `BIFReader` reads it back)."""
    from pgmpy.readwrite import BIFWriter

    BIFWriter(two_slice_network(model)).write(str(path))


class PgmpySliceOracle:
    """One belief update computed by pgmpy (VariableElimination or BeliefPropagation).

    `posterior(prior, act, likelihood)` takes the same inputs as the tracker's update
    (carried joint, summary act name, λ over the observation joint) and returns the
    marginals of every current-slice variable and the joint over the carried ones.
    """

    def __init__(self, model: DialogModel, algorithm: str = "ve") -> None:
        from pgmpy.factors.discrete import TabularCPD
        from pgmpy.models import DiscreteBayesianNetwork

        _quiet_pgmpy()
        if algorithm not in ("ve", "bp"):
            raise ValueError("algorithm is 've' (variable elimination) or 'bp' (junction tree)")
        self.algorithm = algorithm
        self.model = model
        self.compiled = compiled = CompiledSlice(model)
        layout = compiled.layout
        domain = model.domain
        self.prior_states = [f"s{i}" for i in range(compiled.carried_size)]
        self.observed = [v.name for v in layout.observed]
        self.carried = [v.name for v in layout.carried]
        self.queried = [v.name for v in (*layout.hidden, *layout.observed)]
        network = two_slice_network(model)
        self.network = DiscreteBayesianNetwork()
        self.network.add_nodes_from(network.nodes())
        self.network.add_edges_from(network.edges())
        self.network.add_cpds(*network.get_cpds())
        # the carried joint as one root with deterministic children
        for column, var in enumerate(layout.carried):
            node = var.name + "_prev"
            values = np.zeros((var.cardinality, compiled.carried_size))
            values[compiled.carried_enum[:, column], np.arange(compiled.carried_size)] = 1.0
            self.network.add_edge(PRIOR_NODE, node)
            self.network.add_cpds(
                TabularCPD(
                    node,
                    var.cardinality,
                    values.tolist(),
                    evidence=[PRIOR_NODE],
                    evidence_card=[compiled.carried_size],
                    state_names={node: list(var.states), PRIOR_NODE: self.prior_states},
                )
            )
        for name in self.observed:
            self.network.add_edge(name, EVIDENCE_NODE)
        self._observed_states = {v.name: list(v.states) for v in layout.observed}
        self.set_inputs(
            np.full(compiled.carried_size, 1 / compiled.carried_size),
            np.ones(int(np.prod(layout.observed_shape))),
        )
        self.network.check_model()
        self.action = domain.action_variable.name
        self._engine: Any = None

    def set_inputs(self, prior: np.ndarray, likelihood: np.ndarray) -> None:
        from pgmpy.factors.discrete import TabularCPD

        scaled = np.asarray(likelihood, dtype=float) / float(np.max(likelihood))
        self.network.add_cpds(
            _root(PRIOR_NODE, self.prior_states, np.asarray(prior, dtype=float)),
            TabularCPD(
                EVIDENCE_NODE,
                2,
                [(1.0 - scaled).tolist(), scaled.tolist()],
                evidence=self.observed,
                evidence_card=[len(self._observed_states[n]) for n in self.observed],
                state_names={EVIDENCE_NODE: ["0", "1"], **self._observed_states},
            ),
        )

    def engine(self) -> Any:
        from pgmpy.inference import BeliefPropagation, VariableElimination

        if self.algorithm == "bp":
            # a reused BeliefPropagation answers with the old CPDs: rebuild it
            return BeliefPropagation(self.network)
        if self._engine is None:
            self._engine = VariableElimination(self.network)
        return self._engine

    def posterior(
        self, prior: np.ndarray, summary_act: str, likelihood: np.ndarray
    ) -> dict[str, np.ndarray]:
        """Marginals of every hidden and observation variable, and "carried" (the joint)."""
        self.set_inputs(prior, likelihood)
        engine = self.engine()
        evidence = {self.action: summary_act, EVIDENCE_NODE: "1"}
        factors = engine.query(self.queried, evidence=evidence, joint=False, show_progress=False)
        result: dict[str, np.ndarray] = {}
        for name in self.queried:
            factor = factors[name]
            states = self.model.domain.variables[name].states
            result[name] = np.array([factor.get_value(**{name: s}) for s in states])
        joint = engine.query(self.carried, evidence=evidence, joint=True, show_progress=False)
        joint = joint.copy()
        joint.normalize()
        order = [joint.variables.index(n) for n in self.carried]
        values = np.transpose(joint.values, order)
        # pgmpy orders states by its state_names, which are the domain's order
        result["carried"] = values.ravel()
        return result
