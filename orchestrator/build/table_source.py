"""Signals from a table: a CSV file (build/table_csv.py: the header's grammar, the values' rules)
becomes an FMU whose outputs are its columns, so that any input can be driven from recorded data
and the scenario stays portable (the FMU carries the table: exported to SSP it runs in libcosim or
any FMI tool with the same numbers).

A scenario names it `fmu = "@table/drive.csv"` (the file relative to the scenario);
`orchestrator run X.fmu --input drive.csv` connects it to the inputs its columns name. Its outputs:
- a linear column interpolates between rows, a held one (hold, Integer, Boolean, Enumeration)
  keeps each row's value until the next row; before the first row and after the last the outputs
  keep the first and last values;
- after its step to t an output is the table's value at t, the second row's at a time written
  twice (a step change), times within 1e-9 relative of a row's being that row's, as fmpy compares
  them. So the table is a time-known signal: the master steps it after the FMUs it feeds, which
  integrate their step from its value at the step's start, as fmpy applies its inputs;
- with the Boolean parameter `mean = true` a Real output is instead the table's mean over the
  step just taken, and the others are their value at its start: the master steps the table before
  what it feeds (Gauss-Seidel), which hold that mean over the same step.
Where a signal steps (a time written twice, a held column's change) is a breakpoint
(`resources/breakpoints.json`, read by `table_breakpoints`): the master ends a step there where
every FMU takes variable steps (the table does).

The FMU is built once per table content, column types and build recipe (`blocks.recipe`: the build
code, this template included, and pythonfmu) into the per-user cache (a private folder) and found
by their digest; the cache keeps the 64 most recently used tables.
"""

from __future__ import annotations

import hashlib
import json
import os
import shutil
import tempfile
import zipfile
from collections.abc import Mapping, Sequence
from pathlib import Path

from ..errors import UserError
from ..files import private_dir, prune_cache, user_cache_root
from ..fmi.unpack import read_entry
from ..model.fmu import Variable
from ..model.tables import MEAN
from .blocks import Block, recipe
from .fmu_build import build_block
from .table_csv import Signal, decode, read_header, read_rows, typed

MAX_TABLE_BYTES = 256 * 2**20
MAX_CACHED_TABLES = 64  # table FMUs kept in the per-user cache, the most recently used
BREAKPOINTS = "resources/breakpoints.json"

SCRIPT = '''{description!r}

import bisect
import json
import math
import os
from xml.etree.ElementTree import Element, SubElement

from pythonfmu import Boolean, Fmi2Causality, Fmi2Initial, Fmi2Slave, Fmi2Variability, Integer, Real

COLUMNS = {columns!r}  # (output name, FMI type, held, description), in the table's order
ENUMERATIONS = {enumerations!r}  # output name -> (declared type, ((item, value), ...))
KINDS = {{"Real": Real, "Integer": Integer, "Boolean": Boolean, "Enumeration": Integer}}
TIME_TOLERANCE = 1e-9  # relative: a time this close to a row's is that row's (fmpy's math.isclose)


class {name}(Fmi2Slave):
    description = {description!r}
    direct_feedthrough = {{}}  # no inputs

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.{mean} = False
        self.register_variable(Boolean({mean!r}, causality=Fmi2Causality.parameter,
                                       variability=Fmi2Variability.fixed,
                                       description="false: the value at the step's start; true: a Real "
                                                   "output's mean over the step"))
        with open(os.path.join(self.resources, "table.json"), encoding="utf-8") as source:
            table = json.load(source)
        self._times, self._columns = table["time"], table["columns"]
        self._outputs = [values[0] for values in self._columns]
        self._start = self._times[0]
        for i, (output, kind, held, description) in enumerate(COLUMNS):
            self.register_variable(KINDS[kind](
                output, causality=Fmi2Causality.output, initial=Fmi2Initial.exact, description=description,
                variability=Fmi2Variability.discrete if held else Fmi2Variability.continuous,
                getter=lambda i=i: self._outputs[i], setter=lambda value, i=i: self._set(i, value)), nested=False)

    def _set(self, i, value):  # restoring an FMU state
        self._outputs[i] = value

    def to_xml(self, model_options=dict()):
        root = super().to_xml(model_options)
        root.set("variableNamingConvention", "flat")  # a column may hold any name
        if ENUMERATIONS:
            types = Element("TypeDefinitions")
            for declared, items in sorted(set(ENUMERATIONS.values())):
                kind = SubElement(SubElement(types, "SimpleType", name=declared), "Enumeration")
                for item, value in items:
                    SubElement(kind, "Item", name=item, value=str(value))
            root.insert(1, types)  # after <CoSimulation>, before <LogCategories>
            for variable in root.iter("ScalarVariable"):
                if variable.get("name") in ENUMERATIONS:
                    element = variable.find("Integer")
                    element.tag = "Enumeration"
                    element.set("declaredType", ENUMERATIONS[variable.get("name")][0])
        return root

    def setup_experiment(self, start_time, stop_time, tolerance):
        self._start = start_time

    def exit_initialization_mode(self):
        k, t = self._row(self._start)
        self._outputs = [self._value(i, k, t) for i in range(len(COLUMNS))]

    def do_step(self, current_time, step_size):
        end = current_time + step_size
        if not self.{mean}:
            k, t = self._row(end)
            self._outputs = [self._value(i, k, t) for i in range(len(COLUMNS))]
            return True
        k, t = self._row(current_time)
        self._outputs = [self._mean(i, current_time, end) if COLUMNS[i][1] == "Real" else self._value(i, k, t)
                         for i in range(len(COLUMNS))]
        return True

    def _row(self, t):
        """(the last row at or before t, t), t moved onto a row's time within TIME_TOLERANCE."""
        times = self._times
        k = bisect.bisect_right(times, t)
        if k < len(times) and math.isclose(t, times[k], rel_tol=TIME_TOLERANCE):
            t = times[k]
            k = bisect.bisect_right(times, t)
        elif k > 0 and math.isclose(t, times[k - 1], rel_tol=TIME_TOLERANCE):
            t = times[k - 1]
        return k - 1, t

    def _value(self, i, k, t):
        """Column i at t on the piece from row k (k = -1: before the first row)."""
        values = self._columns[i]
        if k < 0:
            return values[0]
        if k >= len(values) - 1 or COLUMNS[i][2]:
            return values[k]
        t0, t1 = self._times[k], self._times[k + 1]
        w0 = (t1 - t) / (t1 - t0)  # fmpy's weights, so that both give the same bits
        return w0 * values[k] + (1 - w0) * values[k + 1]

    def _mean(self, i, a, b):
        """Column i's mean over [a, b]: trapezoids over the pieces between rows (exact for linear
        and held pieces)."""
        k, a = self._row(a)
        _, b = self._row(b)
        if b <= a:
            return float(self._value(i, k, a))
        times, total, p = self._times, 0.0, a
        while True:
            q = min(b, times[k + 1]) if k + 1 < len(times) else b
            total += (self._value(i, k, p) + self._value(i, k, q)) / 2 * (q - p)
            if q >= b:
                return total / (b - a)
            p, k = q, bisect.bisect_right(times, q) - 1
'''


def table_fmu(path: Path, targets: Mapping[str, Sequence[Variable]] | None = None) -> Path:
    """The FMU of the table at `path`, built on first use; `targets`: the inputs each column feeds,
    which type the columns without a KIND. A UserError lists what is wrong with the table."""
    data = _read(path)
    text = decode(path, data)
    header = read_header(path, text)
    signals = typed(header, targets or {})
    digest = hashlib.sha256(data).hexdigest()
    key = hashlib.sha256(f"{recipe()}\0{digest}\0{signals!r}".encode()).hexdigest()
    name = f"Table_{key[:12]}"  # unique per table and types: pythonfmu FMUs of a process share one module cache
    tables = private_dir(user_cache_root() / "tables")
    folder = private_dir(tables / key)
    target = folder / f"{name}.fmu"
    if target.is_file():
        os.utime(folder)  # most recently used: the last to be pruned
        return target
    table = read_rows(header, text, signals)
    # a work folder of this process's own: another process may build the same table at once; the
    # FMU is moved into place whole (the same bytes whoever wins)
    work = Path(tempfile.mkdtemp(prefix=".build-", dir=folder))
    try:
        (work / "table.json").write_text(json.dumps({"time": table.times, "columns": table.values}), encoding="utf-8")
        (work / "breakpoints.json").write_text(json.dumps(table.breakpoints), encoding="utf-8")
        description = f"Signals from the table {path.name} (sha256 {digest[:12]}): one output per column"
        script = work / f"{name}.py"
        script.write_text(SCRIPT.format(name=name, columns=_columns(signals), enumerations=_enumerations(signals),
                                        description=description, mean=MEAN), encoding="utf-8")
        built = work / "out"
        built.mkdir()
        build_block(Block(name, script, (work / "table.json", work / "breakpoints.json"), feedthrough=()), built)
        os.replace(built / target.name, target)
    finally:
        shutil.rmtree(work, ignore_errors=True)
    prune_cache(tables, MAX_CACHED_TABLES, current=folder)
    return target


def table_breakpoints(fmu: Path) -> tuple[float, ...]:
    """The breakpoints a table FMU carries; () for an FMU without them."""
    try:
        found = json.loads(read_entry(fmu, BREAKPOINTS, MAX_TABLE_BYTES))  # within the FMU limits
    except (OSError, KeyError, ValueError, zipfile.BadZipFile):
        return ()
    return tuple(float(t) for t in found) if isinstance(found, list) else ()


def _columns(signals: Sequence[Signal]) -> list[tuple[str, str, bool, str]]:
    # a description ending in [unit] gives a Real its unit (model_description.declare_units)
    return [(s.name, s.type, s.hold, f"column {i} of the table" + (f" [{s.unit}]" if s.unit else ""))
            for i, s in enumerate(signals, start=2)]


def _enumerations(signals: Sequence[Signal]) -> dict[str, tuple[str, tuple[tuple[str, int], ...]]]:
    """Each Enumeration output's declared type and items; a type name that two different item
    lists share is made unique (a connection compares items, not type names)."""
    found, items_of = {}, dict[str, tuple[tuple[str, int], ...]]()
    for s in (s for s in signals if s.type == "Enumeration"):
        declared = s.declared_type
        while items_of.setdefault(declared, s.items) != s.items:
            declared += "_"
        found[s.name] = (declared, s.items)
    return found


def _read(path: Path) -> bytes:
    try:
        if path.stat().st_size > MAX_TABLE_BYTES:
            raise UserError(f"{path}: a table larger than {MAX_TABLE_BYTES >> 20} MiB")
        return path.read_bytes()
    except OSError as exc:
        raise UserError(f"{path}: cannot read the table: {exc.strerror or exc}") from None
