"""Scenario files (TOML): loading and validation, before any FMU is instantiated.

Every problem is collected and reported at once, one line each, naming the file, the line where
it can be found in the text, the key, and a did-you-mean suggestion where one exists. The format
is documented in docs/architecture.md.
"""

from __future__ import annotations

import difflib
import math
import re
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from .errors import ScenarioError
from .fmi import ModelFileError, ModelInfo, read_model_info

ALGORITHMS = ("gauss-seidel", "jacobi")
TOP_KEYS = ("description", "connections", "components", "experiment", "record")
COMPONENT_KEYS = ("fmu", "parameters")
EXPERIMENT_KEYS = ("start", "stop", "step", "algorithm")
RECORD_KEYS = ("variables", "interval")
SETTABLE = ("parameter", "input")
NAME = re.compile(r"^[A-Za-z_][A-Za-z0-9_]*$")
CONNECTION = re.compile(r"^\s*([A-Za-z_]\w*)\.(\S+)\s*->\s*([A-Za-z_]\w*)\.(\S+)\s*$")
STEP_TOLERANCE = 1e-9  # relative: how close (stop - start)/step must be to a whole number


@dataclass(frozen=True)
class Component:
    name: str
    fmu: Path  # absolute
    parameters: dict[str, Any]  # parameters and input start values, typed for their FMI setter
    model: ModelInfo = field(repr=False, compare=False)


@dataclass(frozen=True)
class Connection:
    source: str
    output: str
    target: str
    input: str

    def __str__(self) -> str:
        return f"{self.source}.{self.output} -> {self.target}.{self.input}"


@dataclass(frozen=True)
class Experiment:
    start: float
    stop: float
    step: float
    algorithm: str = "gauss-seidel"

    @property
    def n_steps(self) -> int:
        return round((self.stop - self.start) / self.step)


@dataclass(frozen=True)
class Scenario:
    path: Path
    description: str
    components: dict[str, Component]
    connections: list[Connection]
    experiment: Experiment
    record: list[str] | None  # None: every Real output of every component
    record_interval: float | None  # None: every communication step
    warnings: list[str] = field(default_factory=list)
    text: str = field(default="", repr=False, compare=False)
    overrides: dict[str, Any] = field(default_factory=dict, repr=False)

    def with_overrides(self, overrides: dict[str, Any]) -> Scenario:
        """The same scenario with more parameter values set (validated like the file)."""
        return parse_scenario(self.text, self.path, {**self.overrides, **overrides})

    def recorded_variables(self) -> list[str]:
        if self.record is not None:
            return list(self.record)
        return [f"{c.name}.{v.name}" for c in self.components.values()
                for v in c.model.variables.values() if v.causality == "output" and v.type == "Real"]


def load_scenario(path: str | Path, overrides: dict[str, Any] | None = None) -> Scenario:
    """Read and validate a scenario file; ScenarioError lists every problem."""
    path = Path(path)
    from .ssp import is_ssp, read_ssp  # an SSP archive or folder describes a scenario too

    if is_ssp(path):
        return read_ssp(path, overrides)
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as exc:
        raise ScenarioError(f"{path}: cannot read the scenario file ({exc.strerror})") from None
    return parse_scenario(text, path, overrides)


def parse_scenario(text: str, path: str | Path, overrides: dict[str, Any] | None = None) -> Scenario:
    """Validate scenario `text` as if it were the file `path` (relative FMU paths start there)."""
    return _Validator(text, Path(path), dict(overrides or {})).scenario()


def fmu_paths(path: str | Path) -> list[Path]:
    """The FMU files a scenario names, best effort (for building them before validation)."""
    path = Path(path)
    try:
        data = tomllib.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError):  # ValueError: TOML syntax, or not text at all (an .ssp archive)
        return []
    components = data.get("components")
    if not isinstance(components, dict):
        return []
    return [(path.parent / c["fmu"]).resolve() for c in components.values()
            if isinstance(c, dict) and isinstance(c.get("fmu"), str)]


def parse_cli_value(text: str) -> Any:
    """A --set value: a TOML literal (1e-3, true, 3, "name"), else the text itself."""
    try:
        return tomllib.loads(f"v = {text}")["v"]
    except tomllib.TOMLDecodeError:
        return text


def suggestion(word: str, candidates, prefix: str = "") -> str:
    match = difflib.get_close_matches(word, list(candidates), n=1, cutoff=0.5)
    return f" (did you mean {prefix}{match[0]}?)" if match else ""


class _Lines:
    """Finds where tables, keys and values are written in the TOML text."""

    def __init__(self, text: str):
        self.lines = text.splitlines()

    def _section(self, table: str | None) -> range:
        headers = [i for i, line in enumerate(self.lines) if line.lstrip().startswith("[")]
        if table is None:
            return range(0, headers[0] if headers else len(self.lines))
        parts = r"\s*\.\s*".join(rf'"?{re.escape(p)}"?' for p in table.split("."))
        pattern = re.compile(rf"^\s*\[\s*{parts}\s*\]")
        for i in headers:
            if pattern.match(self.lines[i]):
                end = next((j for j in headers if j > i), len(self.lines))
                return range(i, end)
        return range(0)

    def table(self, table: str) -> int | None:
        section = self._section(table)
        return section.start + 1 if section else None

    def key(self, table: str | None, key: str) -> int | None:
        pattern = re.compile(rf'(?:^|[{{,.\s])"?{re.escape(key)}"?\s*=(?!=)')
        for i in self._section(table):
            if pattern.search(self.lines[i].split("#")[0]):
                return i + 1
        return None

    def value(self, fragment: str, occurrence: int = 0) -> int | None:
        """The line of the `occurrence`-th (from 0) appearance of fragment."""
        found = [i + 1 for i, line in enumerate(self.lines) if fragment in line]
        return found[min(occurrence, len(found) - 1)] if found else None


class _Validator:
    def __init__(self, text: str, path: Path, overrides: dict[str, Any]):
        self.text, self.path, self.overrides = text, path, overrides
        self.where = _Lines(text)
        self.problems: list[tuple[int, str]] = []  # (line or 0, message): reported in line order
        self.warnings: list[str] = []
        self.unreadable: set[str] = set()  # components whose FMU could not be read: not reported twice

    # ---- reporting ----------------------------------------------------------------------
    def _line(self, line: int | None) -> str:
        return f"{self.path}:{line}" if line else f"{self.path}"

    def problem(self, key: str, message: str, line: int | None = None) -> None:
        self.problems.append((line or 0, f"{self._line(line)}: {key}: {message}"))

    def warning(self, key: str, message: str, line: int | None = None) -> None:
        self.warnings.append(f"{self._line(line)}: {key}: {message}")

    def unknown_keys(self, table: dict, allowed: tuple[str, ...], prefix: str | None) -> None:
        for key in table:
            if key not in allowed:
                name = f"{prefix}.{key}" if prefix else key
                self.problem(name, f"unknown key{suggestion(key, allowed)}", self.where.key(prefix, key))

    # ---- the whole file -------------------------------------------------------------------
    def scenario(self) -> Scenario:
        try:
            data = tomllib.loads(self.text)
        except tomllib.TOMLDecodeError as exc:
            found = re.search(r"at line (\d+)", str(exc))
            line = int(found.group(1)) if found else len(self.where.lines) if "end of document" in str(exc) else None
            raise ScenarioError(f"{self._line(line)}: TOML syntax error: {exc}") from None
        self.unknown_keys(data, TOP_KEYS, None)
        description = data.get("description", "")
        if not isinstance(description, str):
            self.problem("description", "must be a string", self.where.key(None, "description"))
        components = self.components(data.get("components"))
        experiment = self.experiment(data.get("experiment"))
        connections = self.connections(data.get("connections", []), components)
        record, interval = self.record(data.get("record", {}), components, experiment)
        for dotted, value in self.overrides.items():
            self.override(dotted, value, components)
        if not self.problems:
            self.unconnected_inputs(components, connections)
            self.feedthrough_loops(components, connections)
        if self.problems:
            raise ScenarioError([message for _, message in sorted(self.problems, key=lambda p: p[0])])
        return Scenario(self.path.resolve(), description, components, connections, experiment, record, interval,
                        self.warnings, self.text, self.overrides)

    # ---- components and values --------------------------------------------------------------
    def components(self, table: Any) -> dict[str, Component]:
        if not isinstance(table, dict) or not table:
            self.problem("components", "at least one [components.NAME] table with an `fmu` is needed")
            return {}
        found = {}
        for name, body in table.items():
            key = f"components.{name}"
            line = self.where.table(key)
            if not NAME.match(name):
                self.problem(key, "a component name is letters, digits and _ (no dots)", line)
                continue
            if not isinstance(body, dict):
                self.problem(key, "must be a table with `fmu` and `parameters`", line)
                continue
            self.unknown_keys(body, COMPONENT_KEYS, key)
            model = self.model(key, body.get("fmu"))
            if model is None:
                self.unreadable.add(name)
            parameters = body.get("parameters", {})
            if not isinstance(parameters, dict):
                self.problem(f"{key}.parameters", "must be a table of name = value", self.where.key(key, "parameters"))
                parameters = {}
            if model is None:
                continue
            typed = {}
            for pname, value in parameters.items():
                line = self.where.key(f"{key}.parameters", pname) or self.where.key(key, pname)
                ok, converted = self.assignment(f"{key}.parameters.{pname}", name, model, pname, value, line)
                if ok:
                    typed[pname] = converted
            found[name] = Component(name, model.path, typed, model)
        return found

    def model(self, key: str, fmu: Any) -> ModelInfo | None:
        line = self.where.key(key, "fmu") or self.where.table(key)
        if not isinstance(fmu, str):
            self.problem(f"{key}.fmu", "missing: the path of the FMU file (relative to the scenario)", line)
            return None
        path = (self.path.parent / fmu).resolve()
        try:
            model = read_model_info(path)
        except ModelFileError as exc:
            hint = " (run `orchestrator build`?)" if str(exc) == "file not found" and path.parent.name == "fmus" else ""
            self.problem(f"{key}.fmu", f"{fmu}: {exc}{hint}", line)
            return None
        if not model.co_simulation:
            self.problem(f"{key}.fmu", f"{fmu}: not a Co-Simulation FMU (no <CoSimulation> element)", line)
            return None
        return model

    def assignment(self, key: str, component: str, model: ModelInfo, name: str, value: Any, line: int | None):
        """Check `component.name = value`; return (ok, the value typed for its setter)."""
        var = model.variables.get(name)
        if var is None:
            hint = suggestion(name, model.with_causality(*SETTABLE), f"{component}.")
            self.problem(key, f"{component} has no parameter or input '{name}'{hint}", line)
            return False, None
        if var.causality not in SETTABLE or var.variability == "constant":
            what = "a constant" if var.variability == "constant" else with_article(var.causality)
            self.problem(key, f"{component}.{name} is {what}; only parameters and inputs can be set", line)
            return False, None
        problem, typed = typed_value(var.type, value)
        if problem:
            self.problem(key, f"{component}.{name} ({var.type}) {problem}", line)
            return False, None
        return True, typed

    def override(self, dotted: str, value: Any, components: dict[str, Component]) -> None:
        key = f"--set {dotted}"
        component, _, name = dotted.partition(".")
        if not name:
            self.problem(key, "expected instance.name=value")
            return
        if component in self.unreadable:
            return
        if component not in components:
            self.problem(key, f"no component '{component}'{suggestion(component, components)}")
            return
        c = components[component]
        ok, typed = self.assignment(key, component, c.model, name, value, None)
        if ok:
            c.parameters[name] = typed

    # ---- experiment ---------------------------------------------------------------------------
    def experiment(self, table: Any) -> Experiment:
        fallback = Experiment(0.0, 1.0, 1.0)
        if not isinstance(table, dict):
            self.problem("experiment", "an [experiment] table with `stop` and `step` is needed")
            return fallback
        self.unknown_keys(table, EXPERIMENT_KEYS, "experiment")
        values = {}
        for key in ("start", "stop", "step"):
            line = self.where.key("experiment", key) or self.where.table("experiment")
            if key not in table:
                if key == "start":
                    values[key] = 0.0
                else:
                    self.problem(f"experiment.{key}", "missing (seconds)", line)
                continue
            problem, number = typed_value("Real", table[key])
            if problem:
                self.problem(f"experiment.{key}", problem, line)
            else:
                values[key] = number
        algorithm = table.get("algorithm", ALGORITHMS[0])
        if algorithm not in ALGORITHMS:
            self.problem("experiment.algorithm", f"{algorithm!r} is not one of {', '.join(ALGORITHMS)}"
                         f"{suggestion(str(algorithm), ALGORITHMS)}", self.where.key("experiment", "algorithm"))
            algorithm = ALGORITHMS[0]
        if len(values) < 3:
            return fallback
        start, stop, step = values["start"], values["stop"], values["step"]
        if stop <= start:
            self.problem("experiment.stop", f"stop = {stop:g} s must be after start = {start:g} s",
                         self.where.key("experiment", "stop"))
        elif step <= 0:
            self.problem("experiment.step", f"step = {step:g} s must be > 0", self.where.key("experiment", "step"))
        elif step > stop - start:
            self.problem("experiment.step", f"step = {step:g} s is longer than the run ({stop - start:g} s)",
                         self.where.key("experiment", "step"))
        else:
            steps = (stop - start) / step
            if abs(steps - round(steps)) > STEP_TOLERANCE * steps:
                nearest = (stop - start) / max(1, round(steps))
                self.problem("experiment.step", f"stop - start = {stop - start:g} s is not a whole number of "
                             f"steps of {step:g} s (did you mean step = {nearest:.6g}?)",
                             self.where.key("experiment", "step"))
            else:
                return Experiment(start, stop, step, algorithm)
        return fallback

    # ---- connections ----------------------------------------------------------------------------
    def connections(self, items: Any, components: dict[str, Component]) -> list[Connection]:
        line = self.where.key(None, "connections")
        if not isinstance(items, list):
            self.problem("connections", 'must be a list of strings like "a.y -> b.u"', line)
            return []
        found, fed, seen = [], {}, {}
        for item in items:
            if isinstance(item, str):
                seen[item] = seen.get(item, -1) + 1
            where = self.where.value(f'"{item}"', seen[item]) if isinstance(item, str) else line
            if not isinstance(item, str) or not (match := CONNECTION.match(item)):
                self.problem("connections", f'{item!r} is not of the form "instance.output -> instance.input"', where)
                continue
            connection = Connection(*match.groups())
            ok = self.endpoint(item, components, connection.source, connection.output, "output", where)
            ok &= self.endpoint(item, components, connection.target, connection.input, "input", where)
            target = f"{connection.target}.{connection.input}"
            if ok and target in fed:
                first, first_line = fed[target]
                self.problem("connections", f'"{item}": {target} is fed twice (also by "{first}"'
                             f'{f" on line {first_line}" if first_line else ""})', where)
            elif ok:
                fed[target] = item, where
                found.append(connection)
        return found

    def endpoint(self, item: str, components: dict[str, Component], component: str, name: str, role: str,
                 line: int | None) -> bool:
        key = f'connections: "{item}"'
        if component in self.unreadable:
            return False
        if component not in components:
            self.problem(key, f"no component '{component}'{suggestion(component, components)}", line)
            return False
        model = components[component].model
        var = model.variables.get(name)
        if var is None:
            hint = suggestion(name, model.with_causality(role), f"{component}.")
            self.problem(key, f"{component} has no {role} '{name}'{hint}", line)
            return False
        if var.causality != role:
            direction = "start at an output" if role == "output" else "end at an input"
            self.problem(key, f"{component}.{name} is {with_article(var.causality)}; a connection must {direction}",
                         line)
            return False
        if var.type != "Real":
            self.problem(key, f"{component}.{name} is {var.type}; only Real variables can be connected", line)
            return False
        return True

    def unconnected_inputs(self, components: dict[str, Component], connections: list[Connection]) -> None:
        fed = {(c.target, c.input) for c in connections}
        for c in components.values():
            for name in c.model.with_causality("input"):
                if (c.name, name) not in fed:
                    start = c.parameters.get(name, c.model.variables[name].start)
                    self.warning(f"components.{c.name}", f"input {c.name}.{name} is not connected; "
                                 f"its start value {start} is used", self.where.table(f"components.{c.name}"))

    def feedthrough_loops(self, components: dict[str, Component], connections: list[Connection]) -> None:
        cycle = feedthrough_cycle(components, connections)
        if cycle:
            outputs = {f"{c.source}.{c.output}" for c in connections}
            start = next(i for i, node in enumerate(cycle) if node in outputs)
            cycle = cycle[start:] + cycle[:start]
            first = next(c for c in connections if f"{c.source}.{c.output}" in cycle)
            self.problem("connections", "direct-feedthrough loop " + " -> ".join(cycle + cycle[:1])
                         + " (every output in it depends directly on an input in it)",
                         self.where.value(f'"{first}"'))

    # ---- recording -------------------------------------------------------------------------------
    def record(self, table: Any, components: dict[str, Component], experiment: Experiment):
        if not isinstance(table, dict):
            self.problem("record", "must be a table with `variables` and `interval`")
            return None, None
        self.unknown_keys(table, RECORD_KEYS, "record")
        variables = table.get("variables")
        line = self.where.key("record", "variables")
        if variables is not None:
            if not isinstance(variables, list) or not all(isinstance(v, str) for v in variables):
                self.problem("record.variables", 'must be a list of "instance.variable" strings', line)
                variables = None
            else:
                for dotted in variables:
                    self.recorded(dotted, components, self.where.value(f'"{dotted}"') or line)
        interval = table.get("interval")
        if interval is not None:
            line = self.where.key("record", "interval")
            problem, interval = typed_value("Real", interval)
            if problem:
                self.problem("record.interval", problem, line)
            elif problem := record_interval_problem(interval, experiment.step):
                self.problem("record.interval", problem, line)
        return variables, interval

    def recorded(self, dotted: str, components: dict[str, Component], line: int | None) -> None:
        component, _, name = dotted.partition(".")
        if component in self.unreadable:
            return
        if component not in components:
            self.problem("record.variables", f"'{dotted}': no component '{component}'"
                         f"{suggestion(component, components)}", line)
            return
        model = components[component].model
        var = model.variables.get(name)
        if var is None:
            hint = suggestion(name, model.variables, f"{component}.")
            self.problem("record.variables", f"{component} has no variable '{name}'{hint}", line)
        elif var.type != "Real":
            self.problem("record.variables", f"{dotted} is {var.type}; only Real variables are recorded", line)


def with_article(word: str) -> str:
    return f"an {word}" if word[0] in "aeiou" else f"a {word}"


def record_interval_problem(interval: float, step: float) -> str | None:
    """Why a recording interval does not fit the communication step, or None."""
    ratio = interval / step
    if ratio < 1 - 1e-9 or abs(ratio - round(ratio)) > 1e-9 * ratio:
        return f"{interval:g} s must be a whole multiple of the step ({step:g} s)"
    return None


def typed_value(fmi_type: str, value: Any) -> tuple[str | None, Any]:
    """(problem or None, the value converted for the FMI setter of `fmi_type`)."""
    if fmi_type == "Real":
        if isinstance(value, bool) or not isinstance(value, int | float):
            return f"must be a number, got {value!r}", None
        try:
            number = float(value)
        except OverflowError:  # an integer beyond the range of a double
            return f"is out of the range of a Real, got {str(value)[:20]}...", None
        if not math.isfinite(number):
            return f"must be finite, got {value!r}", None
        return None, number
    if fmi_type in ("Integer", "Enumeration"):
        if isinstance(value, bool) or not isinstance(value, int):
            return f"must be an integer, got {value!r}", None
        return None, value
    if fmi_type == "Boolean":
        if not isinstance(value, bool):
            return f"must be true or false, got {value!r}", None
        return None, value
    if not isinstance(value, str):
        return f"must be a string, got {value!r}", None
    return None, value


def feedthrough_cycle(components: dict[str, Component], connections: list[Connection]) -> list[str]:
    """A loop of variables 'a.y', 'b.u', 'b.y', ... in which each output depends directly on the
    previous input; [] if there is none."""
    edges: dict[str, list[str]] = {}
    for c in connections:
        edges.setdefault(f"{c.source}.{c.output}", []).append(f"{c.target}.{c.input}")
    for comp in components.values():
        for output, inputs in comp.model.feedthrough.items():
            for name in inputs:
                edges.setdefault(f"{comp.name}.{name}", []).append(f"{comp.name}.{output}")
    state: dict[str, int] = {}  # 1: on the current path, 2: finished
    path: list[str] = []

    def visit(node: str) -> list[str]:
        state[node] = 1
        path.append(node)
        for nxt in edges.get(node, ()):
            if state.get(nxt) == 1:
                return path[path.index(nxt):]
            if nxt not in state and (found := visit(nxt)):
                return found
        state[node] = 2
        path.pop()
        return []

    for node in list(edges):
        if node not in state and (found := visit(node)):
            return found
    return []
