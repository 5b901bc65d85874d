"""The result of a run: named columns `time`, `instance.variable`, and why it stopped early (if it did)."""

from __future__ import annotations

import csv
import warnings
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import SimulationStopped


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
        """Write atomically (a reader never sees a half-written file), every value exactly (see
        `csv_writer`)."""
        from .csv_writer import write_csv  # its tables are built on import: not before a run's first step

        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        return write_csv(path, self.columns, self.data)


def read_csv(path: str | Path) -> Result:
    """A Result from a result.csv written by `Result.to_csv` (numbers only; values bit for bit)."""
    path = Path(path)
    with path.open(encoding="utf-8", newline="") as source:
        columns = next(csv.reader(source), None)
        if not columns:
            raise ValueError(f"{path}: no header line")
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", UserWarning)  # "input contained no data": a header-only file
            data = np.loadtxt(source, delimiter=",", ndmin=2, comments=None)
    return Result(columns, data.reshape(-1, len(columns)))
