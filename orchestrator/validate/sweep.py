"""SweepSpec -> Sweep: the scenario is loaded and validated once, the grid and derived values are
computed, every value a variant sets is checked against the variable it sets, and every problem
names the sweep file's line and key."""

from __future__ import annotations

import dataclasses
import itertools
import math
from typing import Any

import numpy as np

from ..errors import ScenarioError
from ..formats.scenario_file import read_scenario_spec
from ..model.keys import NUMERICS_KEYS
from ..model.problems import ProblemList
from ..model.scenario import Experiment, Scenario, experiment_problems
from ..model.spec import SweepSpec
from ..model.values import shown, suggestion
from ..model.variables import check_assignment, start_value_problem
from ..sweep.expressions import CONSTANTS, Expression, ExpressionError
from ..sweep.metric_kinds import KINDS, METRIC_KEYS
from ..sweep.spec import Metric, Sweep, Variant
from .branch import branch_steps
from .interface import call_timeout_problem, carried
from .names import DOTTED, IDENTIFIER
from .scenario import validate_scenario

MAX_VARIANTS = 1_000_000  # a grid of more variants is refused before it is built


def validate_sweep(spec: SweepSpec) -> Sweep:
    problems = ProblemList(spec.lines.label)
    problems.extend(list(spec.problems))
    scenario = None
    if spec.scenario is not None:
        try:
            # a sweep names a scenario file of any format
            scenario = validate_scenario(read_scenario_spec(spec.path.parent / spec.scenario))
        except ScenarioError as exc:
            for text in exc.problems:
                problems.add("scenario", text, spec.lines.line("scenario"))
    return _SweepValidator(spec, problems).sweep(scenario)


def regrid(sweep: Sweep, grid: dict[str, Any]) -> Sweep:
    """`sweep` with other values for some swept names (lists or grid tables, as in a file); the
    scenario is neither read nor validated again."""
    problems = ProblemList(sweep.spec.lines.label)
    for name in grid:
        if name not in sweep.grid:
            problems.add("regrid", f"'{name}' is not swept{suggestion(name, sweep.grid)}")
    problems.raise_if_any()
    spec = dataclasses.replace(sweep.spec, vary={**sweep.spec.vary, **grid}, problems=())
    return _SweepValidator(spec, problems).sweep(sweep.scenario, experiment_applied=True)


class _SweepValidator:
    def __init__(self, spec: SweepSpec, problems: ProblemList):
        self.spec, self.lines, self.problems = spec, spec.lines, problems
        self.texts: set[str] = set()  # recorded String variables: no metric takes them

    def problem(self, key: str, message: str, *path) -> None:
        self.problems.add(key, message, self.lines.line(*path) if path else None)

    def sweep(self, scenario: Scenario | None, experiment_applied: bool = False) -> Sweep:
        spec = self.spec
        grid = self.grid(spec.vary)
        constants = self.constants(spec.constants, grid)
        derive = self.derive(spec.derive, list(spec.vary), constants)
        if scenario is not None and not experiment_applied:
            scenario = self.experiment(spec.experiment, scenario)
        names = {*grid, *derive, *constants}
        metrics = self.metrics(spec.metrics, scenario, names)
        variants = self.variants(grid, derive, constants) if not self.problems else []
        steps = None
        if scenario is not None:
            self.settable(scenario, [*grid, *derive], variants)
            if spec.branch and not self.problems:
                steps, problems = branch_steps(spec.branch, scenario, [n for n in (*grid, *derive) if "." in n])
                for key, message, *where in problems:
                    self.problem(key, message, *where)
        self.problems.raise_if_any()
        assert scenario is not None  # a sweep file without a valid scenario has a problem, raised above
        return Sweep(spec.path, scenario, grid, tuple(derive), constants, tuple(metrics), tuple(variants), spec,
                     branch_steps=steps)

    # ---- [vary], [constants], [derive] --------------------------------------------------------
    def grid(self, vary: dict[str, Any]) -> dict[str, tuple[float, ...]]:
        if not vary and ("vary",) in self.lines.lines:
            self.problem("vary", "nothing is swept: give at least one name = [values]", "vary")
        grid, size = {}, 1
        for name, spec in vary.items():
            key = f"vary.{name}"
            if not (IDENTIFIER.match(name) or DOTTED.match(name)):
                self.problem(key, "a swept name is instance.variable or a free variable (letters, digits, _)",
                             "vary", name)
                continue
            values = self.grid_values(key, spec, ("vary", name))
            if values is not None:
                grid[name], size = values, size * len(values)
        if size > MAX_VARIANTS:
            self.problem("vary", f"the grid has {size:.3g} variants, more than the {MAX_VARIANTS:,} a sweep may hold",
                         "vary")
            return {}
        return grid

    def grid_values(self, key: str, spec: Any, where: tuple) -> tuple[float, ...] | None:
        if isinstance(spec, list):
            if not spec or not all(_is_finite_number(v) for v in spec):
                self.problem(key, "must be a non-empty list of finite numbers", *where)
                return None
            if len(spec) > MAX_VARIANTS:
                self.problem(key, f"{len(spec):,} values, more than the {MAX_VARIANTS:,} a sweep may hold", *where)
                return None
            return tuple(float(v) for v in spec)
        kinds = [k for k in ("linspace", "logspace") if isinstance(spec, dict) and k in spec]
        if not isinstance(spec, dict) or len(kinds) != 1 or len(spec) != 1:
            hint = suggestion(next(iter(spec)), ("linspace", "logspace")) if isinstance(spec, dict) and spec else ""
            self.problem(key, "must be a list of values, { linspace = [lo, hi, n] } or { logspace = [lo, hi, n] }"
                         f"{hint}", *where)
            return None
        return self.spaced(key, kinds[0], spec[kinds[0]], where)

    def spaced(self, key: str, kind: str, bounds: Any, where: tuple) -> tuple[float, ...] | None:
        if not (isinstance(bounds, list) and len(bounds) == 3 and all(_is_finite_number(v) for v in bounds[:2])
                and isinstance(bounds[2], int) and not isinstance(bounds[2], bool) and bounds[2] >= 1):
            self.problem(key, f"{kind} = [lo, hi, n] with finite numbers lo, hi and a whole number n >= 1", *where)
            return None
        lo, hi, n = float(bounds[0]), float(bounds[1]), bounds[2]
        if n > MAX_VARIANTS:
            self.problem(key, f"n = {n:.3g} values, more than the {MAX_VARIANTS:,} a sweep may hold", *where)
            return None
        if kind == "linspace":
            return tuple(float(v) for v in np.linspace(lo, hi, n))
        if lo <= 0 or hi <= 0:
            self.problem(key, f"logspace end values must be > 0 (they are values, not exponents), got [{lo:g}, {hi:g}]",
                         *where)
            return None
        values = np.geomspace(lo, hi, n)
        values[0], values[-1] = lo, hi  # exactly as written
        return tuple(float(v) for v in values)

    def constants(self, table: dict[str, Any], grid) -> dict[str, float]:
        found = {}
        for name, value in table.items():
            key, where = f"constants.{name}", ("constants", name)
            if not IDENTIFIER.match(name):
                self.problem(key, "a constant's name is letters, digits and _", *where)
            elif name in grid or name in CONSTANTS:
                self.problem(key, f"'{name}' is {'swept' if name in grid else 'a built-in constant'}", *where)
            elif not _is_finite_number(value):
                self.problem(key, f"must be a finite number, got {shown(value)}", *where)
            else:
                found[name] = float(value)
        return found

    def derive(self, table: dict[str, Any], swept: list[str], constants) -> dict[str, Expression]:
        found: dict[str, Expression] = {}
        for name, text in table.items():
            key, where = f"derive.{name}", ("derive", name)
            if not (IDENTIFIER.match(name) or DOTTED.match(name)):
                self.problem(key, "a derived name is instance.variable or a free variable", *where)
            elif name in swept or name in constants:
                self.problem(key, f"'{name}' is already {'swept' if name in swept else 'a constant'}", *where)
            elif not isinstance(text, str):
                self.problem(key, f'must be an expression in quotes, e.g. "(2*r + 1) * m_o", got {text!r}'[:200],
                             *where)
            else:
                expression = self.expression(key, text, where)
                if expression is not None:
                    known = [*swept, *constants, *found]  # a derived value may use the ones above it
                    for used in expression.names:
                        if used not in known:
                            self.problem(key, f"{text!r}: unknown name '{used}'{suggestion(used, known)}"
                                         " (swept, [constants] or derived above)", *where)
                    found[name] = expression
        return found

    def expression(self, key: str, text: str, where: tuple) -> Expression | None:
        try:
            return Expression(text)
        except ExpressionError as exc:
            shown = text if len(text) <= 60 else text[:57] + "..."
            self.problem(key, f"{shown!r}: {exc}", *where)
            return None

    # ---- [experiment] and the scenario's parameters -------------------------------------------
    def experiment(self, table: dict[str, Any], scenario: Scenario) -> Scenario:
        if not table:
            return scenario
        values = dataclasses.asdict(scenario.experiment)
        unreadable = False
        for key, value in table.items():
            where = ("experiment", key)
            if key not in values:
                self.problem(f"experiment.{key}", f"unknown key{suggestion(key, values)}", *where)
            elif key == "algorithm":
                values[key] = value if isinstance(value, str) else repr(value)
            elif key in NUMERICS_KEYS:  # as written (max_iterations stays an integer): checked below
                values[key] = value
            elif not _is_finite_number(value):
                self.problem(f"experiment.{key}", f"must be a number of seconds, got {shown(value)}", *where)
                unreadable = True
            else:
                values[key] = float(value)
        if unreadable:
            return scenario
        found = experiment_problems(values, scenario.record_interval)
        if "call_timeout" in table and (problem := call_timeout_problem(values["call_timeout"])):
            found.append(("call_timeout", problem))
        for key, message in found:
            self.problem(f"experiment.{key}" if key else "experiment", message, "experiment", key)
        # the call_timeout reaches the instances with the components' models
        return scenario if found else carried(dataclasses.replace(scenario, experiment=Experiment(**values)))

    def settable(self, scenario: Scenario, names: list[str], variants: list[Variant]) -> None:
        """Every value a variant sets must suit the variable it sets (checked for all variants)."""
        for name in names:
            if "." not in name:
                continue
            table = "vary" if name in self.spec.vary else "derive"
            key, where = f"{table}.{name}", (table, name)
            component, _, variable = name.partition(".")
            if component not in scenario.components:
                self.problem(key, f"no component '{component}' in the scenario"
                             f"{suggestion(component, scenario.components)}", *where)
                continue
            model = scenario.components[component].model
            var = model.variables.get(variable)
            unsettable = check_assignment(component, model, variable, None)[0] if var is None \
                else start_value_problem(component, var, model.fmi_version)
            if unsettable:
                self.problem(key, unsettable, *where)
                continue
            for variant in variants:
                problem, _ = check_assignment(component, model, variable, variant.overrides[name])
                if problem:
                    at = ", ".join(f"{k} = {v:g}" for k, v in variant.values.items() if k in self.spec.vary)
                    self.problem(key, f"{problem} (at {at})", *where)
                    break

    # ---- [metrics] ---------------------------------------------------------------------------
    def metrics(self, table: dict[str, Any], scenario: Scenario | None, names: set[str]) -> list[Metric]:
        if not table and ("metrics",) in self.lines.lines:
            self.problem("metrics", "no metrics: give at least one name = { kind = ..., signal = ..., window = ... }",
                         "metrics")
        signals, run_length = None, math.inf  # no scenario to check the metrics against
        if scenario is not None:
            signals = scenario.recorded_columns()  # an array's elements by name: `y[1]`, ...
            self.texts = {name for name in signals if _variable_type(scenario, name) in ("String", "Binary")}
            run_length = scenario.experiment.stop - scenario.experiment.start
        found = []
        for name, spec in table.items():
            key, where = f"metrics.{name}", ("metrics", name)
            if name in names or name in ("status", "message"):
                self.problem(key, f"'{name}' is already a column of the summary", *where)
            elif not isinstance(spec, dict):
                self.problem(key, "must be a table { kind = ..., signal = ..., window = ... }", *where)
            elif (metric := self.metric(key, name, spec, signals, names, run_length, where)) is not None:
                found.append(metric)
        return found

    def metric(self, key, name, spec, signals, names, run_length, where) -> Metric | None:
        before = len(self.problems)
        kind = spec.get("kind")
        if not isinstance(kind, str) or kind not in KINDS:
            self.problem(key, f"kind {shown(kind)} is not one of {', '.join(KINDS)}{suggestion(str(kind), KINDS)}",
                         *where)
            return None
        allowed = ("kind", "signal", "window", *KINDS[kind].options)
        for k in spec:
            if k not in allowed:
                hint = suggestion(k, allowed) if k not in METRIC_KEYS else f" (not used by kind {kind})"
                self.problem(f"{key}.{k}", f"unknown key{hint}", *where)
        for k in ("signal", "reference" if kind == "phase_lag_deg" else None, "frequency_of"):
            if k is not None and (k != "frequency_of" or k in spec):
                self.signal(f"{key}.{k}", spec.get(k), signals, where)
        self.metric_numbers(key, spec, names, run_length, where)
        if len(self.problems) > before:
            return None
        frequency, tolerance = spec.get("frequency"), spec.get("tolerance")
        return Metric(name, kind, spec["signal"], float(spec["window"]),
                      float(frequency) if _is_finite_number(frequency) else frequency,
                      spec.get("frequency_of"), spec.get("reference"),
                      float(tolerance) if tolerance is not None else None)

    def metric_numbers(self, key, spec, names, run_length, where) -> None:
        window = spec.get("window")
        if not _is_finite_number(window) or not window > 0:
            self.problem(f"{key}.window", f"the final window in seconds (> 0) is needed, got {shown(window)}",
                         *where)
        elif window > run_length:
            self.problem(f"{key}.window", f"{window:g} s is longer than the run ({run_length:g} s)", *where)
        frequency = spec.get("frequency")
        if frequency is not None and "frequency_of" in spec:
            self.problem(f"{key}.frequency", "give frequency or frequency_of, not both", *where)
        if isinstance(frequency, str):
            if frequency not in names:
                self.problem(f"{key}.frequency", f"'{frequency}' is not swept, derived or a constant"
                             f"{suggestion(frequency, names)}", *where)
        elif frequency is not None and not (_is_finite_number(frequency) and frequency > 0):
            self.problem(f"{key}.frequency", f"a frequency in Hz (> 0) or a swept name, got {shown(frequency)}",
                         *where)
        tolerance = spec.get("tolerance")
        if tolerance is not None and not (_is_finite_number(tolerance) and 0 < tolerance < 1):
            self.problem(f"{key}.tolerance", f"a relative spread between 0 and 1, got {shown(tolerance)}", *where)

    def signal(self, key: str, value: Any, signals: list[str] | None, where: tuple) -> None:
        if not isinstance(value, str):
            self.problem(key, f"the name of a recorded variable (instance.variable), got {shown(value)}", *where)
        elif signals is not None and value not in signals:
            self.problem(key, f"'{value}' is not recorded by the scenario{suggestion(value, signals)}", *where)
        elif value in self.texts:
            self.problem(key, f"'{value}' is a String; a metric needs a number", *where)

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
                        self.problem(f"derive.{name}", f"{expression.text!r} at {at}: {exc}", "derive", name)
                    values[name] = scope[name] = math.nan
            found.append(Variant(values, {k: v for k, v in values.items() if "." in k}))
        return found


def _is_finite_number(value: Any) -> bool:
    if isinstance(value, bool) or not isinstance(value, int | float):
        return False
    try:
        return math.isfinite(value)
    except OverflowError:  # an integer beyond the range of a double
        return False


def _variable_type(scenario: Scenario, dotted: str) -> str | None:
    """The type of a variable or array element `instance.name`, or None."""
    component, _, name = dotted.partition(".")
    found = scenario.components[component].model.value_of(name) if component in scenario.components else None
    return found[0].type if found is not None else None
