"""No import cycle between the first-level packages of ozmimic.

The graph has an edge A → B when any module of A imports any module of B: at module
level or inside a function, absolute or relative, under ``if TYPE_CHECKING`` or not (an
import moved into a function to dodge a cycle is still the cycle). A cycle is broken by
moving the shared piece to the package that owns it, or by inverting the dependency (an
area states what it needs from the runtime as a Protocol in its own ``runtime.py``).
"""

from __future__ import annotations

import itertools
from collections import defaultdict

from tests.unit.import_graph import PACKAGE_ROOT, ROOT, Import, all_imports, imports_of

# Cycles left on purpose, each as the set of packages in it, with the reason. Empty: none.
KNOWN_CYCLES: dict[frozenset[str], str] = {}


def package_graph() -> dict[str, dict[str, list[Import]]]:
    """source → target → the imports that make the edge."""
    graph: dict[str, dict[str, list[Import]]] = defaultdict(lambda: defaultdict(list))
    for found in all_imports():
        target = found.target
        if target is None or target == found.source or ROOT in (target, found.source):
            continue
        graph[found.source][target].append(found)
    return graph


def strongly_connected(graph: dict[str, dict[str, list[Import]]]) -> list[list[str]]:
    """Tarjan's algorithm: the groups of packages that reach each other."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    groups: list[list[str]] = []

    def visit(node: str) -> None:
        index[node] = low[node] = len(index)
        stack.append(node)
        on_stack.add(node)
        for successor in sorted(graph.get(node, {})):
            if successor not in index:
                visit(successor)
                low[node] = min(low[node], low[successor])
            elif successor in on_stack:
                low[node] = min(low[node], index[successor])
        if low[node] == index[node]:
            group: list[str] = []
            while True:
                member = stack.pop()
                on_stack.discard(member)
                group.append(member)
                if member == node:
                    break
            groups.append(sorted(group))

    nodes = set(graph) | {t for targets in graph.values() for t in targets}
    for node in sorted(nodes):
        if node not in index:
            visit(node)
    return [group for group in groups if len(group) > 1]


def one_cycle(graph: dict[str, dict[str, list[Import]]], group: list[str]) -> list[str]:
    """A shortest cycle through the group's first member: a → b → … → a."""
    members = set(group)
    start = group[0]
    paths: dict[str, list[str]] = {start: [start]}
    frontier = [start]
    while frontier:
        following: list[str] = []
        for node in frontier:
            for successor in sorted(graph[node]):
                if successor not in members:
                    continue
                if successor == start:
                    return [*paths[node], start]
                if successor not in paths:
                    paths[successor] = [*paths[node], successor]
                    following.append(successor)
        frontier = following
    raise AssertionError(f"no cycle through {start} in {group}")


def describe(graph: dict[str, dict[str, list[Import]]], group: list[str]) -> str:
    cycle = one_cycle(graph, group)
    lines = [f"cycle {' → '.join(cycle)} (all of: {', '.join(group)})"]
    for source, target in itertools.pairwise(cycle):
        lines.append(f"  {source} → {target}:")
        lines.extend(f"      {found}" for found in graph[source][target][:5])
    return "\n".join(lines)


def test_the_graph_sees_every_kind_of_import() -> None:
    source = (
        "from typing import TYPE_CHECKING\n"
        "from . import engine\n"
        "from ..auth import deps\n"
        "from .. import registry\n"
        "import ozmimic.bus.events\n"
        "if TYPE_CHECKING:\n"
        "    from ozmimic.app.runtime import Runtime\n"
        "def later():\n"
        "    from ozmimic.review.service import ReviewService\n"
    )
    found = imports_of(PACKAGE_ROOT / "dialogs" / "service.py", source)
    assert {f.module for f in found if f.target} == {
        "ozmimic.dialogs.engine",
        "ozmimic.auth.deps",
        "ozmimic.registry",
        "ozmimic.bus.events",
        "ozmimic.app.runtime",
        "ozmimic.review.service",
    }
    assert {f.target for f in found if f.target} == {
        "dialogs",
        "auth",
        "registry",
        "bus",
        "app",
        "review",
    }
    # `cli.serve` imports the app inside `serve()`: a real function-level edge.
    assert "app" in package_graph()["cli"]


def test_no_import_cycle_between_packages() -> None:
    graph = package_graph()
    cycles = [group for group in strongly_connected(graph) if frozenset(group) not in KNOWN_CYCLES]
    assert not cycles, "import cycles between ozmimic's packages:\n" + "\n".join(
        describe(graph, group) for group in cycles
    )


def test_known_cycles_are_still_cycles() -> None:
    """A documented exception that was fixed must leave the list."""
    present = {frozenset(group) for group in strongly_connected(package_graph())}
    assert set(KNOWN_CYCLES) <= present
