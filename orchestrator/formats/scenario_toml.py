"""Scenario files (TOML) -> ScenarioSpec. Only the shape is checked here (tables, key names, value
kinds); everything that needs the FMUs is `orchestrator.validate`'s."""

from __future__ import annotations

import math
import re
from pathlib import Path
from typing import Any

from ..model.keys import COMPONENT_KEYS, EXPERIMENT_KEYS, NUMERICS_KEYS, RECORD_KEYS, SCENARIO_KEYS
from ..model.problems import ProblemList
from ..model.scenario import Connection
from ..model.spec import ComponentSpec, ConnectionSpec, ExperimentSpec, LineMap, RecordSpec, ScenarioSpec
from ..model.values import suggestion
from .toml_source import index_lines, parse_toml, read_toml

NAME = re.compile(r"^[A-Za-z_][A-Za-z0-9_]*$")
CONNECTION = re.compile(r"^\s*([A-Za-z_]\w*)\.(\S+)\s*->\s*([A-Za-z_]\w*)\.(\S+)\s*$")


def read_scenario_toml(path: str | Path) -> ScenarioSpec:
    path = Path(path)
    data, lines = read_toml(path, "scenario file")
    return scenario_spec(data, lines, path)


def parse_scenario_text(text: str, path: str | Path) -> ScenarioSpec:
    """The spec of scenario `text` as if it were the file `path` (relative FMU paths start there)."""
    path = Path(path)
    return scenario_spec(parse_toml(text, str(path)), LineMap(str(path), index_lines(text)), path)


def scenario_spec(data: dict[str, Any], lines: LineMap, path: Path) -> ScenarioSpec:
    reader = _Reader(lines)
    reader.unknown_keys(data, SCENARIO_KEYS, ())
    description = data.get("description", "")
    if not isinstance(description, str):
        reader.problem(("description",), "must be a string")
        description = ""
    return ScenarioSpec(
        path=path.resolve(), base=path.resolve().parent, lines=lines, description=description,
        components=reader.components(data.get("components")),
        connections=reader.connections(data.get("connections", [])),
        experiment=reader.experiment(data.get("experiment")), record=reader.record(data.get("record", {})),
        problems=tuple(reader.problems.items))


def is_number(value: Any) -> bool:
    return isinstance(value, int | float) and not isinstance(value, bool)


class _Reader:
    def __init__(self, lines: LineMap):
        self.lines = lines
        self.problems = ProblemList(lines.label)

    def problem(self, path: tuple, message: str, key: str | None = None) -> None:
        self.problems.add(key or ".".join(map(str, path)), message, self.lines.line(*path))

    def unknown_keys(self, table: dict, allowed: tuple[str, ...], where: tuple) -> None:
        for key in table:
            if key not in allowed:
                self.problem((*where, key), f"unknown key{suggestion(key, allowed)}")

    def components(self, table: Any) -> tuple[ComponentSpec, ...]:
        if not isinstance(table, dict) or not table:
            self.problem(("components",), "at least one [components.NAME] table with an `fmu` is needed")
            return ()
        found = []
        for name, body in table.items():
            where = ("components", name)
            if not NAME.match(name):
                self.problem(where, "a component name is letters, digits and _ (no dots)")
            elif not isinstance(body, dict):
                self.problem(where, "must be a table with `fmu` and `parameters`")
            else:
                self.unknown_keys(body, COMPONENT_KEYS, where)
                fmu, parameters = body.get("fmu"), body.get("parameters", {})
                if not isinstance(fmu, str) or not fmu:
                    self.problem((*where, "fmu"), "missing: the path of the FMU file (relative to the scenario)")
                if not isinstance(parameters, dict):
                    self.problem((*where, "parameters"), "must be a table of name = value")
                    parameters = {}
                found.append(ComponentSpec(name, fmu if isinstance(fmu, str) else "", dict(parameters),
                                           body.get("tolerance"), body.get("kind"),
                                           body.get("isolation")))  # checked by the validator
        return tuple(found)

    def connections(self, items: Any) -> tuple[ConnectionSpec, ...]:
        if not isinstance(items, list):
            self.problem(("connections",), 'must be a list of strings like "a.y -> b.u"')
            return ()
        found = []
        for index, item in enumerate(items):
            match = CONNECTION.match(item) if isinstance(item, str) else None
            if match is None:
                self.problem(("connections", index), f'{item!r} is not of the form "instance.output -> instance.input"',
                             key="connections")
            else:
                source, output, target, input_ = match.groups()  # four groups, none optional
                found.append(ConnectionSpec(Connection(source, output, target, input_), item, index))
        return tuple(found)

    def experiment(self, table: Any) -> ExperimentSpec | None:
        if table is None:
            return None
        if not isinstance(table, dict):
            self.problem(("experiment",), "must be a table with `stop` and `step`")
            return ExperimentSpec()
        self.unknown_keys(table, EXPERIMENT_KEYS, ("experiment",))
        values: dict[str, Any] = {}
        for key in ("start", "stop", "step"):
            if key in table:
                values[key] = self.seconds(("experiment", key), table[key])
        for key in NUMERICS_KEYS:
            if key in table:  # checked with the rest of the experiment by the validator
                values[key] = table[key]
        algorithm = table.get("algorithm")
        if algorithm is not None and not isinstance(algorithm, str):
            self.problem(("experiment", "algorithm"), f"must be a string, got {algorithm!r}")
            algorithm = None
        return ExperimentSpec(**values, algorithm=algorithm)

    def seconds(self, path: tuple, value: Any) -> float | None:
        if not is_number(value):
            self.problem(path, f"must be a number (seconds), got {value!r}"[:200])
            return None
        try:
            number = float(value)
        except OverflowError:
            number = math.inf
        if not math.isfinite(number):
            self.problem(path, f"must be a finite number of seconds, got {str(value)[:30]}")
            return None
        return number

    def record(self, table: Any) -> RecordSpec:
        if not isinstance(table, dict):
            self.problem(("record",), "must be a table with `variables` and `interval`")
            return RecordSpec()
        self.unknown_keys(table, RECORD_KEYS, ("record",))
        variables = table.get("variables")
        if variables is not None and not (isinstance(variables, list) and all(isinstance(v, str) for v in variables)):
            self.problem(("record", "variables"), 'must be a list of "instance.variable" strings')
            variables = None
        interval = table.get("interval")
        if interval is not None:
            interval = self.seconds(("record", "interval"), interval)
        return RecordSpec(tuple(variables) if variables is not None else None, interval)
