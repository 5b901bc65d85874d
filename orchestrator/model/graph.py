"""The scenario as a graph of variables: direct-feedthrough cycles and the stepping order."""

from __future__ import annotations

from collections.abc import Iterable, Mapping


def feedthrough_cycle(components: Mapping, connections: Iterable) -> list[str]:
    """A loop of variables 'a.y', 'b.u', 'b.y', ... in which each output depends directly on the
    previous input; [] if there is none. `components` maps names to objects with a `.model`."""
    edges: dict[str, list[str]] = {}
    for c in connections:
        edges.setdefault(f"{c.source}.{c.output}", []).append(f"{c.target}.{c.input}")
    for name, component in components.items():
        for output, inputs in component.model.feedthrough.items():
            for variable in inputs:
                edges.setdefault(f"{name}.{variable}", []).append(f"{name}.{output}")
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
