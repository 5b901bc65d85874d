"""The scenario as a graph of variables: direct-feedthrough cycles, the algebraic loops they
form, and the stepping order."""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from dataclasses import dataclass


@dataclass(frozen=True)
class AlgebraicLoop:
    """Components whose outputs depend on each other's inputs directly, and the connections
    between them that close the loop (their sources are the loop's unknowns)."""

    members: tuple[str, ...]  # in declaration order
    connections: tuple  # Connection objects inside the loop

    def __str__(self) -> str:
        return "loop " + " + ".join(self.members) + " (" + ", ".join(str(c) for c in self.connections) + ")"


def _edges(components: Mapping, connections: Iterable) -> dict[str, list[str]]:
    edges: dict[str, list[str]] = {}
    for c in connections:
        edges.setdefault(f"{c.source}.{c.output}", []).append(f"{c.target}.{c.input}")
    for name, component in components.items():
        for output, inputs in component.model.feedthrough.items():
            for variable in inputs:
                edges.setdefault(f"{name}.{variable}", []).append(f"{name}.{output}")
    return edges


def algebraic_loops(components: Mapping, connections: Iterable) -> list[AlgebraicLoop]:
    """Every strongly connected set of variables with a cycle, as the components and connections
    in it; components sharing variables of one set form one loop."""
    connections = list(connections)
    edges = _edges(components, connections)
    names = list(components)
    loops = []
    for group in _strong_components(edges):
        inside = set(group)
        members = sorted({node.partition(".")[0] for node in group}, key=names.index)
        closing = tuple(c for c in connections if f"{c.source}.{c.output}" in inside
                        and f"{c.target}.{c.input}" in inside)
        if closing:
            loops.append(AlgebraicLoop(tuple(members), closing))
    return loops


def _strong_components(edges: dict[str, list[str]]) -> list[list[str]]:
    """Tarjan's strongly connected components of more than one node, iteratively."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    found = []
    for root in list(edges):
        if root in index:
            continue
        work = [(root, iter(edges.get(root, ())))]
        index[root] = low[root] = len(index)
        stack.append(root)
        on_stack.add(root)
        while work:
            node, successors = work[-1]
            nxt = next(successors, None)
            if nxt is not None:
                if nxt not in index:
                    index[nxt] = low[nxt] = len(index)
                    stack.append(nxt)
                    on_stack.add(nxt)
                    work.append((nxt, iter(edges.get(nxt, ()))))
                elif nxt in on_stack:
                    low[node] = min(low[node], index[nxt])
                continue
            work.pop()
            if work:
                low[work[-1][0]] = min(low[work[-1][0]], low[node])
            if low[node] == index[node]:
                group = []
                while True:
                    member = stack.pop()
                    on_stack.discard(member)
                    group.append(member)
                    if member == node:
                        break
                if len(group) > 1:
                    found.append(group)
    return found


def feedthrough_cycle(components: Mapping, connections: Iterable) -> list[str]:
    """A loop of variables 'a.y', 'b.u', 'b.y', ... in which each output depends directly on the
    previous input; [] if there is none. `components` maps names to objects with a `.model`."""
    edges = _edges(components, connections)
    state: dict[str, int] = {}  # 1: on the current path, 2: finished
    for root in list(edges):
        if root in state:
            continue
        path, stack = [root], [iter(edges.get(root, ()))]
        state[root] = 1
        while stack:  # iterative depth-first search: no recursion limit on large graphs
            nxt = next(stack[-1], None)
            if nxt is None:
                state[path.pop()] = 2
                stack.pop()
            elif state.get(nxt) == 1:
                return path[path.index(nxt):]
            elif nxt not in state:
                state[nxt] = 1
                path.append(nxt)
                stack.append(iter(edges.get(nxt, ())))
    return []


def stepping_order(names: list[str], connections: Iterable) -> list[str]:
    """Components in dependency order (sources first); inside a loop, the first declared goes first."""
    feeds: dict[str, set[str]] = {name: set() for name in names}
    for c in connections:
        if c.source != c.target:
            feeds[c.target].add(c.source)
    order: list[str] = []
    placed: set[str] = set()
    while len(order) < len(names):
        remaining = [n for n in names if n not in placed]
        chosen = min(remaining, key=lambda n: (len(feeds[n] - placed), names.index(n)))
        order.append(chosen)
        placed.add(chosen)
    return order
