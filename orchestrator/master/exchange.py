"""The shared value buffer of a run: every exchanged or recorded Real output, the per-instance
readers that fill it (fmi2GetReal into a slice) and the feeds that copy sources into inputs."""

from __future__ import annotations

import numpy as np

from ..fmi import FmuInstance, RealBuffer
from ..model.scenario import Connection


class Exchange:
    def __init__(self, instances: dict[str, FmuInstance], connections: tuple[Connection, ...], recorded: list[str]):
        wanted: dict[str, list[str]] = {name: [] for name in instances}
        for dotted in [f"{c.source}.{c.output}" for c in connections] + recorded:
            instance, _, variable = dotted.partition(".")
            if variable not in wanted[instance]:
                wanted[instance].append(variable)
        self.names = [f"{i}.{v}" for i, variables in wanted.items() for v in variables]
        self.index = {name: k for k, name in enumerate(self.names)}
        self.buffer = RealBuffer(len(self.names))
        self.array = self.buffer.array
        self.readers, offset = {}, 0
        for name, variables in wanted.items():
            if variables:
                self.readers[name] = instances[name].real_reader(variables, self.buffer.slice(offset, len(variables)))
            offset += len(variables)
        self.feeds = {name: self._feed(instances[name], [c for c in connections if c.target == name])
                      for name in instances}

    def _feed(self, instance: FmuInstance, connections: list[Connection]):
        if not connections:
            return None
        values, inputs = self.buffer.values, RealBuffer(len(connections)).values
        pairs = [(j, self.index[f"{c.source}.{c.output}"]) for j, c in enumerate(connections)]
        write = instance.real_writer([c.input for c in connections], inputs)

        def feed() -> int:
            for dst, src in pairs:
                inputs[dst] = values[src]
            return write()

        return feed

    def non_finite(self) -> str | None:
        """The first exchanged/recorded variable that is NaN or infinite (None after a false alarm)."""
        bad = np.flatnonzero(~np.isfinite(self.array))
        return self.names[bad[0]] if len(bad) else None
