"""Sweep files (TOML): loading, validation, the grid of variants and their derived values.

Validation works like a scenario's: every problem at once, each naming the file, line and key,
with a did-you-mean. A swept name `instance.variable` sets that parameter; any other name is a
free variable for `[derive]`. The format is documented in docs/architecture.md.
"""

from __future__ import annotations

import dataclasses
import itertools
import math
import re
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from .errors import ScenarioError
from .expressions import CONSTANTS, Expression, ExpressionError
from .scenario import (
    ALGORITHMS,
    STEP_TOLERANCE,
    Experiment,
    Scenario,
    load_scenario,
    record_interval_problem,
    suggestion,
)
from .sweep_variant import Metric

TOP_KEYS = ("description", "scenario", "vary", "derive", "constants", "metrics", "experiment")
EXPERIMENT_KEYS = ("start", "stop", "step", "algorithm")
METRIC_KEYS = ("kind", "signal", "window", "frequency", "frequency_of", "reference", "tolerance")
# kind -> keys it accepts beyond kind/signal/window
METRIC_KINDS = {
    "mean": ("frequency", "frequency_of"),
    "mean_abs": ("frequency", "frequency_of"),
    "amplitude": ("frequency", "frequency_of"),
    "amplitude_deg": ("frequency", "frequency_of"),
    "phase_lag_deg": ("frequency", "frequency_of", "reference"),
    "frequency": (),
    "periodic": ("tolerance",),
    "ripple": ("frequency", "frequency_of"),
}
SETTABLE = ("parameter", "input")
IDENTIFIER = re.compile(r"^[A-Za-z_]\w*$")
DOTTED = re.compile(r"^[A-Za-z_]\w*\.\S+$")


@dataclass(frozen=True)
class Variant:
    values: dict[str, float]  # swept and derived values, by column name
    overrides: dict[str, float]  # the ones that set a parameter: instance.variable -> value


@dataclass(frozen=True)
class Sweep:
    path: Path
    scenario: Scenario  # the base scenario with the sweep's [experiment] applied
    grid: dict[str, tuple[float, ...]]  # swept name -> values; the variants are their product
    derived: tuple[str, ...]
    constants: dict[str, float]
    metrics: tuple[Metric, ...]
    variants: tuple[Variant, ...]
    data: dict[str, Any] = field(repr=False, compare=False)  # the parsed file, for with_grid

    @property
    def parameter_columns(self) -> list[str]:
        return [*self.grid, *self.derived]

    @property
    def columns(self) -> list[str]:
        return [*self.parameter_columns, *(metric.name for metric in self.metrics), "status", "message"]

    def with_grid(self, grid: dict[str, Any]) -> Sweep:
        """The same sweep with some swept names given other values (lists or grid tables)."""
        unknown = [f"{self.path}: with_grid: '{name}' is not swept{suggestion(name, self.grid)}"
                   for name in grid if name not in self.grid]
        if unknown:
            raise ScenarioError(unknown)
        data = {**self.data, "vary": {**self.data["vary"], **grid}}
        return _Validator(self.path, self.path.read_text(encoding="utf-8"), data).sweep()


def load_sweep(path: str | Path) -> Sweep:
    """Read and validate a sweep file and its scenario; ScenarioError lists every problem."""
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as exc:
        raise ScenarioError(f"{path}: cannot read the sweep file ({exc.strerror})") from None
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        found = re.search(r"at line (\d+)", str(exc))
        raise ScenarioError(f"{path}{':' + found.group(1) if found else ''}: TOML syntax error: {exc}") from None
    return _Validator(path, text, data).sweep()


def sweep_fmu_paths(path: str | Path) -> list[Path]:
    """The FMUs of a sweep file's scenario, best effort (to build them before validation)."""
    from .scenario import fmu_paths

    path = Path(path)
    try:
        scenario = tomllib.loads(path.read_text(encoding="utf-8")).get("scenario")
    except (OSError, ValueError):
        return []
    return fmu_paths(path.parent / scenario) if isinstance(scenario, str) else []


class _Validator:
    def __init__(self, path: Path, text: str, data: dict[str, Any]):
        self.path, self.data = path, data
        self.lines = text.splitlines()
        self.problems: list[tuple[int, str]] = []

    # ---- reporting ---------------------------------------------------------------------------
    def line_of(self, table: str | None, key: str | None = None) -> int | None:
        """Line of `[table]` (or of `key = ` inside it, or of the top-level key)."""
        start, end = 0, len(self.lines)
        if table is not None:
            header = re.compile(rf"^\s*\[\s*{re.escape(table)}\s*\]")
            start = next((i for i, line in enumerate(self.lines) if header.match(line)), None)
            if start is None:
                return None
            end = next((i for i in range(start + 1, len(self.lines)) if self.lines[i].lstrip().startswith("[")), end)
            if key is None:
                return start + 1
        else:
            end = next((i for i, line in enumerate(self.lines) if line.lstrip().startswith("[")), end)
        pattern = re.compile(rf'^\s*"?{re.escape(key)}"?\s*=')
        return next((i + 1 for i in range(start, end) if pattern.match(self.lines[i])), None)

    def problem(self, key: str, message: str, line: int | None = None) -> None:
        where = f"{self.path}:{line}" if line else f"{self.path}"
        self.problems.append((line or 0, f"{where}: {key}: {message}"))

    def table(self, name: str, required: bool) -> dict[str, Any]:
        value = self.data.get(name, None)
        if value is None:
            if required:
                self.problem(name, f"missing: a [{name}] table is needed")
            return {}
        if not isinstance(value, dict):
            self.problem(name, "must be a table", self.line_of(None, name))
            return {}
        return value

    # ---- the whole file ------------------------------------------------------------------------
    def sweep(self) -> Sweep:
        for key in self.data:
            if key not in TOP_KEYS:
                self.problem(key, f"unknown key{suggestion(key, TOP_KEYS)}", self.line_of(None, key) or
                             self.line_of(key))
        scenario = self.scenario()
        grid = self.grid(self.table("vary", required=True))
        constants = self.constants(self.table("constants", required=False), grid)
        derive = self.derive(self.table("derive", required=False), list(self.table("vary", False)), constants)
        if scenario is not None:
            scenario = self.experiment(self.table("experiment", required=False), scenario)
            self.settable(scenario, [*grid, *derive])
        names = {*grid, *derive, *constants}
        metrics = self.metrics(self.table("metrics", required=True), scenario, names)
        variants = self.variants(grid, derive, constants) if not self.problems else ()
        if scenario is not None and variants and not self.problems:
            self.values_accepted(scenario, variants[0])
        if self.problems:
            raise ScenarioError([message for _, message in sorted(self.problems, key=lambda p: p[0])])
        return Sweep(self.path, scenario, grid, tuple(derive), constants, tuple(metrics), tuple(variants), self.data)

    def scenario(self) -> Scenario | None:
        name, line = self.data.get("scenario"), self.line_of(None, "scenario")
        if not isinstance(name, str):
            self.problem("scenario", "missing: the path of the scenario file (relative to the sweep file)", line)
            return None
        try:
            return load_scenario(self.path.parent / name)
        except ScenarioError as exc:
            for text in exc.problems:
                self.problem("scenario", text, line)
            return None

    # ---- [vary], [constants], [derive] --------------------------------------------------------
    def grid(self, vary: dict[str, Any]) -> dict[str, tuple[float, ...]]:
        if not vary and "vary" in self.data:
            self.problem("vary", "nothing is swept: give at least one name = [values]", self.line_of("vary"))
        grid = {}
        for name, spec in vary.items():
            key, line = f"vary.{name}", self.line_of("vary", name)
            if not (IDENTIFIER.match(name) or DOTTED.match(name)):
                self.problem(key, "a swept name is instance.variable or a free variable (letters, digits, _)", line)
                continue
            values = self.grid_values(key, spec, line)
            if values is not None:
                grid[name] = values
        return grid

    def grid_values(self, key: str, spec: Any, line: int | None) -> tuple[float, ...] | None:
        if isinstance(spec, list):
            if not spec or not all(_is_number(v) for v in spec):
                self.problem(key, "must be a non-empty list of numbers", line)
                return None
            return tuple(float(v) for v in spec)
        kinds = [k for k in ("linspace", "logspace") if isinstance(spec, dict) and k in spec]
        if not isinstance(spec, dict) or len(kinds) != 1 or len(spec) != 1:
            hint = suggestion(next(iter(spec)), ("linspace", "logspace")) if isinstance(spec, dict) and spec else ""
            self.problem(key, f"must be a list of values, {{ linspace = [lo, hi, n] }} or {{ logspace = [lo, hi, n] }}"
                         f"{hint}", line)
            return None
        kind, bounds = kinds[0], spec[kinds[0]]
        if not (isinstance(bounds, list) and len(bounds) == 3 and all(_is_number(v) for v in bounds[:2])
                and isinstance(bounds[2], int) and not isinstance(bounds[2], bool) and bounds[2] >= 1):
            self.problem(key, f"{kind} = [lo, hi, n] with numbers lo, hi and a whole number n >= 1", line)
            return None
        lo, hi, n = float(bounds[0]), float(bounds[1]), bounds[2]
        if kind == "linspace":
            return tuple(float(v) for v in np.linspace(lo, hi, n))
        if lo <= 0 or hi <= 0:
            self.problem(key, f"logspace end values must be > 0 (they are values, not exponents), got [{lo:g}, {hi:g}]",
                         line)
            return None
        values = np.geomspace(lo, hi, n)
        values[0], values[-1] = lo, hi  # exactly as written
        return tuple(float(v) for v in values)

    def constants(self, table: dict[str, Any], grid) -> dict[str, float]:
        found = {}
        for name, value in table.items():
            key, line = f"constants.{name}", self.line_of("constants", name)
            if not IDENTIFIER.match(name):
                self.problem(key, "a constant's name is letters, digits and _", line)
            elif name in grid or name in CONSTANTS:
                self.problem(key, f"'{name}' is {'swept' if name in grid else 'a built-in constant'}", line)
            elif not _is_number(value) or not math.isfinite(value):
                self.problem(key, f"must be a finite number, got {value!r}", line)
            else:
                found[name] = float(value)
        return found

    def derive(self, table: dict[str, Any], swept: list[str], constants) -> dict[str, Expression]:
        found: dict[str, Expression] = {}
        for name, text in table.items():
            key, line = f"derive.{name}", self.line_of("derive", name)
            if not (IDENTIFIER.match(name) or DOTTED.match(name)):
                self.problem(key, "a derived name is instance.variable or a free variable", line)
                continue
            if name in swept or name in constants:
                self.problem(key, f"'{name}' is already {'swept' if name in swept else 'a constant'}", line)
                continue
            if not isinstance(text, str):
                self.problem(key, f'must be an expression in quotes, e.g. "(2*r + 1) * m_o", got {text!r}', line)
                continue
            try:
                expression = Expression(text)
            except ExpressionError as exc:
                self.problem(key, f"{text!r}: {exc}", line)
                continue
            known = [*swept, *constants, *found]  # a derived value may use the ones above it
            for used in expression.names:
                if used not in known:
                    self.problem(key, f"{text!r}: unknown name '{used}'{suggestion(used, known)}"
                                 " (swept, [constants] or derived above)", line)
            found[name] = expression
        return found

    # ---- [experiment] and the scenario's parameters -------------------------------------------
    def experiment(self, table: dict[str, Any], scenario: Scenario) -> Scenario:
        if not table:
            return scenario
        values = dataclasses.asdict(scenario.experiment)
        for key, value in table.items():
            line = self.line_of("experiment", key)
            if key not in EXPERIMENT_KEYS:
                self.problem(f"experiment.{key}", f"unknown key{suggestion(key, EXPERIMENT_KEYS)}", line)
            elif key == "algorithm":
                if value not in ALGORITHMS:
                    self.problem("experiment.algorithm", f"{value!r} is not one of {', '.join(ALGORITHMS)}"
                                 f"{suggestion(str(value), ALGORITHMS)}", line)
                else:
                    values[key] = value
            elif not _is_number(value) or not math.isfinite(value):
                self.problem(f"experiment.{key}", f"must be a number of seconds, got {value!r}", line)
            else:
                values[key] = float(value)
        start, stop, step = values["start"], values["stop"], values["step"]
        steps = (stop - start) / step if step > 0 else 0.0
        line = self.line_of("experiment")
        if stop <= start or step <= 0 or step > stop - start:
            self.problem("experiment", f"start = {start:g}, stop = {stop:g}, step = {step:g} s: need start < stop "
                         "and 0 < step <= stop - start", line)
        elif abs(steps - round(steps)) > STEP_TOLERANCE * steps:
            self.problem("experiment", f"stop - start = {stop - start:g} s is not a whole number of steps of "
                         f"{step:g} s", line)
        elif scenario.record_interval and (problem := record_interval_problem(scenario.record_interval, step)):
            self.problem("experiment.step", f"the scenario's [record] interval {problem}", line)
        return dataclasses.replace(scenario, experiment=Experiment(**values))

    def settable(self, scenario: Scenario, names: list[str]) -> None:
        for name in names:
            if "." not in name:
                continue
            table = "vary" if name in self.data.get("vary", {}) else "derive"
            key, line = f"{table}.{name}", self.line_of(table, name)
            component, _, variable = name.partition(".")
            if component not in scenario.components:
                self.problem(key, f"no component '{component}' in the scenario"
                             f"{suggestion(component, scenario.components)}", line)
                continue
            model = scenario.components[component].model
            var = model.variables.get(variable)
            if var is None or var.causality not in SETTABLE or var.variability == "constant":
                what = "no" if var is None else f"{var.causality} '{variable}' but no settable"
                self.problem(key, f"{component} has {what} parameter or input '{variable}'"
                             f"{suggestion(variable, model.with_causality(*SETTABLE), component + '.')}", line)

    def values_accepted(self, scenario: Scenario, variant: Variant) -> None:
        """Let the scenario validate the types of the values a variant sets (same for all)."""
        try:
            scenario.with_overrides(variant.overrides)
        except ScenarioError as exc:
            for text in exc.problems:
                self.problem("vary", f"the scenario refuses the values: {text.split('--set ', 1)[-1]}",
                             self.line_of("vary"))

    # ---- [metrics] ---------------------------------------------------------------------------
    def metrics(self, table: dict[str, Any], scenario: Scenario | None, names: set[str]) -> list[Metric]:
        if not table and "metrics" in self.data:
            self.problem("metrics", "no metrics: give at least one name = { kind = ..., signal = ..., window = ... }",
                         self.line_of("metrics"))
        signals = scenario.recorded_variables() if scenario is not None else None
        run_length = scenario.experiment.stop - scenario.experiment.start if scenario is not None else math.inf
        found = []
        for name, spec in table.items():
            key, line = f"metrics.{name}", self.line_of("metrics", name)
            if name in names or name in ("status", "message"):
                self.problem(key, f"'{name}' is already a column of the summary", line)
                continue
            if not isinstance(spec, dict):
                self.problem(key, "must be a table { kind = ..., signal = ..., window = ... }", line)
                continue
            metric = self.metric(key, name, spec, signals, names, run_length, line)
            if metric is not None:
                found.append(metric)
        return found

    def metric(self, key, name, spec, signals, names, run_length, line) -> Metric | None:
        before = len(self.problems)
        kind = spec.get("kind")
        if kind not in METRIC_KINDS:
            self.problem(key, f"kind {kind!r} is not one of {', '.join(METRIC_KINDS)}"
                         f"{suggestion(str(kind), METRIC_KINDS)}", line)
            return None
        allowed = ("kind", "signal", "window", *METRIC_KINDS[kind])
        for k in spec:
            if k not in allowed:
                hint = suggestion(k, allowed) if k not in METRIC_KEYS else f" (not used by kind {kind})"
                self.problem(f"{key}.{k}", f"unknown key{hint}", line)
        for k in ("signal", "reference" if kind == "phase_lag_deg" else None, "frequency_of"):
            if k is not None and (k != "frequency_of" or k in spec):
                self.signal(f"{key}.{k}", spec.get(k), signals, line)
        window = spec.get("window")
        if not _is_number(window) or not window > 0:
            self.problem(f"{key}.window", f"the final window in seconds (> 0) is needed, got {window!r}", line)
        elif window > run_length:
            self.problem(f"{key}.window", f"{window:g} s is longer than the run ({run_length:g} s)", line)
        frequency = spec.get("frequency")
        if frequency is not None and "frequency_of" in spec:
            self.problem(f"{key}.frequency", "give frequency or frequency_of, not both", line)
        if isinstance(frequency, str):
            if frequency not in names:
                self.problem(f"{key}.frequency", f"'{frequency}' is not swept, derived or a constant"
                             f"{suggestion(frequency, names)}", line)
        elif frequency is not None and not (_is_number(frequency) and frequency > 0):
            self.problem(f"{key}.frequency", f"a frequency in Hz (> 0) or a swept name, got {frequency!r}", line)
        tolerance = spec.get("tolerance")
        if tolerance is not None and not (_is_number(tolerance) and 0 < tolerance < 1):
            self.problem(f"{key}.tolerance", f"a relative spread between 0 and 1, got {tolerance!r}", line)
        if len(self.problems) > before:
            return None
        return Metric(name, kind, spec["signal"], float(window),
                      float(frequency) if _is_number(frequency) else frequency,
                      spec.get("frequency_of"), spec.get("reference"),
                      float(tolerance) if tolerance is not None else None)

    def signal(self, key: str, value: Any, signals: list[str] | None, line: int | None) -> None:
        if not isinstance(value, str):
            self.problem(key, f"the name of a recorded variable (instance.variable), got {value!r}", line)
        elif signals is not None and value not in signals:
            self.problem(key, f"'{value}' is not recorded by the scenario{suggestion(value, signals)}", line)

    # ---- the variants --------------------------------------------------------------------------
    def variants(self, grid, derive: dict[str, Expression], constants) -> list[Variant]:
        found, reported = [], set()
        for combination in itertools.product(*grid.values()):
            values = dict(zip(grid, combination, strict=True))
            scope = {**constants, **values}
            for name, expression in derive.items():
                try:
                    values[name] = scope[name] = expression.evaluate(scope)
                except ExpressionError as exc:
                    if name not in reported:  # once per key, for the first variant where it fails
                        reported.add(name)
                        at = ", ".join(f"{k} = {v:g}" for k, v in zip(grid, combination, strict=True))
                        self.problem(f"derive.{name}", f"{expression.text!r} at {at}: {exc}",
                                     self.line_of("derive", name))
                    values[name] = math.nan
            found.append(Variant(values, {k: v for k, v in values.items() if "." in k}))
        return found


def _is_number(value: Any) -> bool:
    return isinstance(value, int | float) and not isinstance(value, bool)
