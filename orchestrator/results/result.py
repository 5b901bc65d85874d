"""The result of a run: named columns `time`, `instance.variable`, and why it stopped early (if it did)."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import SimulationStopped
from ..files import atomic_write


@dataclass
class Result:
    columns: list[str]  # "time" first
    data: np.ndarray  # rows x columns; row 0 is the state after initialization
    stopped: SimulationStopped | None = None

    def __getitem__(self, column: str) -> np.ndarray:
        try:
            return self.data[:, self.columns.index(column)]
        except ValueError:
            raise KeyError(f"no column {column!r}; recorded: {', '.join(self.columns[1:])}") from None

    @property
    def time(self) -> np.ndarray:
        return self.data[:, 0]

    def __len__(self) -> int:
        return len(self.data)

    def to_csv(self, path: str | Path) -> Path:
        """Write atomically: a reader never sees a half-written file."""
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)

        def write(out) -> None:
            out.write((",".join(self.columns) + "\n").encode("utf-8"))
            np.savetxt(out, self.data, delimiter=",", fmt="%.17g")

        return atomic_write(path, write)


def read_csv(path: str | Path) -> Result:
    """A Result from a result.csv written by `Result.to_csv`."""
    path = Path(path)
    with path.open(encoding="utf-8") as source:
        columns = source.readline().strip().split(",")
        data = np.loadtxt(source, delimiter=",", ndmin=2).reshape(-1, len(columns))
    return Result(columns, data)
