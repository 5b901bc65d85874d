"""The result of a run: named columns `time`, `instance.variable`, and why it stopped early (if it did)."""

from __future__ import annotations

import csv
import io
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..errors import SimulationStopped
from ..files import atomic_write

INTEGER_TYPES = ("Integer", "Enumeration", "Boolean")  # written as integers (Booleans 0/1)


@dataclass(frozen=True)
class EndedBy:
    """An FMU that ended the run itself (fmi2Discard with fmi2Terminated true), and when."""

    instance: str
    time: float  # its fmi2LastSuccessfulTime

    def __str__(self) -> str:
        return f"{self.instance} ended the run at t = {self.time:.6g} s (the FMU requested termination)"


@dataclass
class Result:
    columns: list[str]  # "time" first
    data: np.ndarray  # rows x columns, as doubles (Integer, Enumeration and Boolean exact; NaN for Strings)
    stopped: SimulationStopped | None = None
    types: tuple[str, ...] | None = None  # the FMI type of each column; None: all Real
    strings: dict[str, list[str]] = field(default_factory=dict)  # the values of String columns
    ended_by: EndedBy | None = None  # a normal end before the stop time, asked for by an FMU

    def __getitem__(self, column: str) -> np.ndarray:
        if column in self.strings:
            return np.array(self.strings[column], dtype=object)
        try:
            return self.data[:, self.columns.index(column)]
        except ValueError:
            raise KeyError(f"no column {column!r}; recorded: {', '.join(self.columns[1:])}") from None

    @property
    def time(self) -> np.ndarray:
        return self.data[:, 0]

    def __len__(self) -> int:
        return len(self.data)

    def column_type(self, column: str) -> str:
        return "Real" if self.types is None else self.types[self.columns.index(column)]

    def to_csv(self, path: str | Path) -> Path:
        """Write atomically: a reader never sees a half-written file. Reals as %.17g, integers as
        integers, Booleans 0/1, Strings quoted (a quote inside doubled)."""
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        formats = ["%d" if t in INTEGER_TYPES else "%.17g" for t in (self.types or ["Real"] * len(self.columns))]

        def write(out) -> None:
            out.write((",".join(self.columns) + "\n").encode("utf-8"))
            if not self.strings:
                np.savetxt(out, self.data, delimiter=",", fmt=formats)
                return
            texts = {self.columns.index(name): values for name, values in self.strings.items()}
            for r, row in enumerate(self.data):
                fields = [_quoted(texts[c][r]) if c in texts else formats[c] % value for c, value in enumerate(row)]
                out.write((",".join(fields) + "\n").encode("utf-8"))

        return atomic_write(path, write)


def _quoted(text: str) -> str:
    return '"' + text.replace('"', '""') + '"'


def read_csv(path: str | Path) -> Result:
    """A Result from a result.csv written by `Result.to_csv` (quoted columns are String columns)."""
    path = Path(path)
    with path.open(encoding="utf-8", newline="") as source:
        columns = source.readline().strip().split(",")
        body = source.read()
    if '"' not in body:
        data = np.loadtxt(io.StringIO(body), delimiter=",", ndmin=2).reshape(-1, len(columns))
        return Result(columns, data)
    rows = list(csv.reader(io.StringIO(body), quoting=csv.QUOTE_NONNUMERIC))  # unquoted fields read as floats
    data = np.array([[v if isinstance(v, float) else np.nan for v in row] for row in rows]).reshape(-1, len(columns))
    strings = {columns[c]: [row[c] for row in rows] for c in range(len(columns)) if rows and isinstance(rows[0][c], str)}
    return Result(columns, data, strings=strings)
