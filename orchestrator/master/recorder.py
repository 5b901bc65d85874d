"""Rows of a run: the shared buffer copied into a preallocated array every `every` steps; the time
column is the grid t0 + k*every*h itself, filled in at the end."""

from __future__ import annotations

import numpy as np

from ..errors import SimulationStopped
from ..results import Result
from .exchange import Exchange


class Recorder:
    def __init__(self, exchange: Exchange, n_steps: int, every: int):
        self.every = every
        self.source = exchange.array
        self.data = np.empty((n_steps // every + 1, len(exchange.array)))
        self.rows = 0

    def record(self) -> None:
        self.data[self.rows] = self.source
        self.rows += 1

    def result(self, exchange: Exchange, recorded: list[str], t0: float, h: float,
               stopped: SimulationStopped | None) -> Result:
        table = np.empty((self.rows, 1 + len(recorded)))
        table[:, 0] = t0 + np.arange(self.rows) * (self.every * h)
        table[:, 1:] = self.data[: self.rows][:, [exchange.index[name] for name in recorded]]
        return Result(["time", *recorded], table, stopped)
