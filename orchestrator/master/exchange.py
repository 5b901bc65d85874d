"""The shared value buffers of a run: every exchanged or recorded output, one buffer per kind of FMI
call (Real, Integer, Boolean, String), the per-instance readers that fill them (fmi2GetXxx into a
slice) and the feeds that copy sources into inputs. A run of Real variables only has one buffer,
one reader and one writer per instance: the per-step path of the Real-only case is unchanged."""

from __future__ import annotations

import numpy as np

from ..fmi import FmuInstance, Status
from ..fmi.buffers import GETTERS, KIND_OF, KINDS, SETTERS, TypedBuffer
from ..model.scenario import Connection


class Calls:
    """Several prebound FMI calls as one `() -> status`; after a failure `function` names the call."""

    __slots__ = ("calls", "function")

    def __init__(self, calls: list[tuple[str, object]]):
        self.calls, self.function = calls, calls[0][0]

    def __call__(self) -> int:
        worst = 0  # fmi2OK
        for function, call in self.calls:
            status = call()
            if status:
                if status > Status.WARNING:
                    self.function = function
                    return status
                worst = status
        return worst


class Exchange:
    def __init__(self, instances: dict[str, FmuInstance], connections: tuple[Connection, ...], recorded: list[str]):
        wanted: dict[str, dict[str, list[str]]] = {name: {kind: [] for kind in KINDS} for name in instances}
        self.types: dict[str, str] = {}  # instance.variable -> its FMI type
        for dotted in [f"{c.source}.{c.output}" for c in connections] + recorded:
            instance, _, variable = dotted.partition(".")
            self.types[dotted] = fmi_type = instances[instance].model.variables[variable].type
            if variable not in wanted[instance][KIND_OF[fmi_type]]:
                wanted[instance][KIND_OF[fmi_type]].append(variable)
        self.slots: dict[str, tuple[str, int]] = {}  # instance.variable -> (buffer kind, index)
        for kind in KINDS:
            names = [f"{i}.{v}" for i, kinds in wanted.items() for v in kinds[kind]]
            self.slots.update((name, (kind, k)) for k, name in enumerate(names))
        counts = {kind: sum(len(kinds[kind]) for kinds in wanted.values()) for kind in KINDS}
        self.buffers = {kind: TypedBuffer(kind, n) for kind, n in counts.items() if n or kind == "Real"}
        self.names = [name for name, (kind, _) in self.slots.items() if kind == "Real"]  # the Real buffer's
        self.index = {name: k for name, (kind, k) in self.slots.items() if kind == "Real"}
        self.buffer = self.buffers["Real"]
        self.array = self.buffer.array
        self.readers = self._readers(instances, wanted)
        self.feeds = {name: self._feed(instances[name], [c for c in connections if c.target == name])
                      for name in instances}

    def _readers(self, instances: dict[str, FmuInstance], wanted: dict[str, dict[str, list[str]]]) -> dict:
        readers, offsets = {}, dict.fromkeys(KINDS, 0)
        for name, kinds in wanted.items():
            calls = []
            for kind, variables in kinds.items():
                if variables:
                    buffer = self.buffers[kind].slice(offsets[kind], len(variables))
                    calls.append((GETTERS[kind], instances[name].reader(kind, variables, buffer)))
                    offsets[kind] += len(variables)
            if calls:
                readers[name] = calls[0][1] if len(calls) == 1 else Calls(calls)
        return readers

    def _feed(self, instance: FmuInstance, connections: list[Connection]):
        if not connections:
            return None
        by_kind: dict[str, list[Connection]] = {}
        for c in connections:
            by_kind.setdefault(KIND_OF[instance.model.variables[c.input].type], []).append(c)
        pairs, writes = [], []
        for kind, group in by_kind.items():
            inputs = TypedBuffer(kind, len(group)).values
            for j, c in enumerate(group):
                source_kind, k = self.slots[f"{c.source}.{c.output}"]
                pairs.append((inputs, j, self.buffers[source_kind].values, k))
            writes.append((SETTERS[kind], instance.writer(kind, [c.input for c in group], inputs)))
        conversions = [(pair[0], pair[1], c.factor, c.offset) for pair, c in
                       zip(pairs, [c for group in by_kind.values() for c in group], strict=True) if c.converts]
        if not conversions and len(writes) == 1 and all(source is self.buffer.values for _, _, source, _ in pairs):
            return _real_feed(pairs, writes[0][1])
        return _TypedFeed(pairs, Calls(writes), conversions)

    def non_finite(self) -> str | None:
        """The first exchanged/recorded Real variable that is NaN or infinite (None after a false alarm)."""
        bad = np.flatnonzero(~np.isfinite(self.array))
        return self.names[bad[0]] if len(bad) else None


class _TypedFeed:
    """The feed of inputs of several kinds, or with unit conversions: copies (Integer -> Real
    converts here), input = factor * output + offset where the units differ, then one
    fmi2SetXxx per kind; `function` names the call that failed."""

    __slots__ = ("pairs", "write", "conversions")

    def __init__(self, pairs, write: Calls, conversions=()):
        self.pairs, self.write, self.conversions = pairs, write, conversions

    def __call__(self) -> int:
        for inputs, dst, source, src in self.pairs:
            inputs[dst] = source[src]
        for inputs, dst, factor, offset in self.conversions:
            inputs[dst] = factor * inputs[dst] + offset
        return self.write()

    @property
    def function(self) -> str:
        return self.write.function


def _real_feed(pairs, write):
    """The feed of Real inputs from Real outputs: plain index copies and one fmi2SetReal."""
    inputs, values = pairs[0][0], pairs[0][2]
    copies = [(dst, src) for _, dst, _, src in pairs]

    def feed() -> int:
        for dst, src in copies:
            inputs[dst] = values[src]
        return write()

    return feed
