"""θ: the parameters of the dialog DBN as an immutable value object."""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import numpy as np

from ozmimic.domain import PREVIOUS_PREFIX, Domain

ROW_SUM_TOLERANCE = 1e-6
SERIAL_VERSION = 1


def pgmpy_node_name(parent: str) -> str:
    """Node name of a (possibly previous-slice) variable in the pgmpy networks and BIF."""
    if parent.startswith(PREVIOUS_PREFIX):
        return parent.removeprefix(PREVIOUS_PREFIX) + "_prev"
    return parent


def _frozen(array: np.ndarray) -> np.ndarray:
    array = np.array(array, dtype=float, copy=True)
    array.setflags(write=False)
    return array


class DialogModel:
    """The CPDs of one slice of the dialog DBN (θ) for a domain.

    Immutable: `with_cpds` returns a new model. `cpds[name]` has shape
    ``(*parent_cardinalities, cardinality)`` in the domain's parent order; the
    variables the domain marks `learnable` are what EM changes, all others
    (history, observation model) are clamped and never touched.
    """

    def __init__(
        self,
        domain: Domain,
        cpds: Mapping[str, np.ndarray],
        initial: Mapping[str, np.ndarray] | None = None,
    ) -> None:
        self.domain = domain
        expected = {name for name, v in domain.variables.items() if v.cpd is not None}
        if set(cpds) != expected:
            raise ValueError(
                f"model for domain {domain.name!r} needs CPDs for {sorted(expected)}, "
                f"got {sorted(cpds)}"
            )
        checked: dict[str, np.ndarray] = {}
        for name, values in cpds.items():
            var = domain.variables[name]
            array = np.asarray(values, dtype=float)
            template = var.cpd
            assert template is not None
            if array.shape != template.shape:
                raise ValueError(f"CPD {name!r} has shape {array.shape}, expected {template.shape}")
            _check_rows(name, array)
            checked[name] = _frozen(array)
        self.cpds: Mapping[str, np.ndarray] = checked
        init: dict[str, np.ndarray] = {}
        for name, var in domain.variables.items():
            if var.initial is None:
                continue
            values = np.asarray((initial or {}).get(name, var.initial), dtype=float)
            if values.shape != var.initial.shape:
                raise ValueError(f"initial {name!r} has shape {values.shape}")
            _check_rows(f"initial {name}", values)
            init[name] = _frozen(values)
        self.initial: Mapping[str, np.ndarray] = init

    @classmethod
    def from_domain(cls, domain: Domain) -> DialogModel:
        """The hand-crafted parameters written in the domain file."""
        cpds = {name: v.cpd for name, v in domain.variables.items() if v.cpd is not None}
        return cls(domain, cpds)

    def with_cpds(self, updates: Mapping[str, np.ndarray]) -> DialogModel:
        """A copy with some CPDs replaced (e.g. the learnable ones after EM)."""
        return DialogModel(self.domain, {**self.cpds, **updates}, self.initial)

    @property
    def learnable(self) -> tuple[str, ...]:
        return tuple(n for n in self.cpds if self.domain.variables[n].learnable)

    @property
    def clamped(self) -> tuple[str, ...]:
        return tuple(n for n in self.cpds if not self.domain.variables[n].learnable)

    # --- serialisation ---------------------------------------------------------------
    def to_dict(self) -> dict[str, Any]:
        """JSON-able form; floats survive JSON exactly, so `from_dict` is an exact inverse."""
        return {
            "version": SERIAL_VERSION,
            "domain": self.domain.name,
            "cpds": {name: array.tolist() for name, array in self.cpds.items()},
            "initial": {name: array.tolist() for name, array in self.initial.items()},
        }

    @classmethod
    def from_dict(cls, data: Mapping[str, Any], domain: Domain) -> DialogModel:
        if data.get("domain") != domain.name:
            raise ValueError(
                f"model was made for domain {data.get('domain')!r}, not {domain.name!r}"
            )
        if data.get("version") != SERIAL_VERSION:
            raise ValueError(f"unknown model format version {data.get('version')!r}")
        cpds = {name: np.asarray(values, dtype=float) for name, values in data["cpds"].items()}
        initial = {
            name: np.asarray(values, dtype=float) for name, values in data["initial"].items()
        }
        return cls(domain, cpds, initial)

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, DialogModel):
            return NotImplemented
        return (
            self.domain.name == other.domain.name
            and self.cpds.keys() == other.cpds.keys()
            and all(np.array_equal(self.cpds[n], other.cpds[n]) for n in self.cpds)
            and all(np.array_equal(self.initial[n], other.initial[n]) for n in self.initial)
        )

    def __hash__(self) -> int:
        return hash((self.domain.name, *(a.tobytes() for a in self.cpds.values())))

    def __repr__(self) -> str:
        return f"DialogModel(domain={self.domain.name!r}, learnable={list(self.learnable)})"

    # --- pgmpy layout ----------------------------------------------------------------
    def tabular_cpds(self) -> list[dict[str, Any]]:
        """Every CPD in pgmpy `TabularCPD` layout.

        `values[i][j]` is P(variable = state i | parent configuration j), the last
        parent varying fastest; previous-slice parents are named ``<name>_prev``.
        """
        result = []
        for name, array in self.cpds.items():
            var = self.domain.variables[name]
            parents = [pgmpy_node_name(p) for p in var.parents]
            columns = math.prod(array.shape[:-1])
            state_names = {name: list(var.states)}
            for parent, node in zip(var.parents, parents, strict=True):
                state_names[node] = list(
                    self.domain.variables[parent.removeprefix(PREVIOUS_PREFIX)].states
                )
            result.append(
                {
                    "variable": name,
                    "variable_card": var.cardinality,
                    "parents": parents,
                    "evidence_card": list(array.shape[:-1]),
                    "state_names": state_names,
                    "values": array.reshape(columns, var.cardinality).T.tolist(),
                    "learnable": var.learnable,
                }
            )
        return result

    def to_pgmpy(self) -> Any:
        """The two-slice `DiscreteBayesianNetwork` (see `ozmimic.belief.pgmpy_export`)."""
        from ozmimic.belief.pgmpy_export import two_slice_network

        return two_slice_network(self)

    def write_bif(self, path: Any) -> None:
        """Write the two-slice network as a BIF file that pgmpy and other tools read."""
        from ozmimic.belief.pgmpy_export import write_bif

        write_bif(self, path)


def _check_rows(name: str, array: np.ndarray) -> None:
    if not np.all(np.isfinite(array)) or np.any(array < 0):
        raise ValueError(f"CPD {name!r} has negative or non-finite entries")
    sums = array.sum(axis=-1)
    worst = float(np.max(np.abs(sums - 1.0)))
    if worst > ROW_SUM_TOLERANCE:
        raise ValueError(f"CPD {name!r} has a row summing to {1.0 + worst:.6g}, not 1")
