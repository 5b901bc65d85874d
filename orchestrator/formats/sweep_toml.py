"""Sweep files (TOML) -> SweepSpec: tables and key names; the values are the validator's."""

from __future__ import annotations

import re
from pathlib import Path

from ..model.keys import SWEEP_KEYS
from ..model.problems import ProblemList
from ..model.spec import SweepSpec
from ..model.values import suggestion
from .toml_source import read_toml

TABLES = ("vary", "derive", "constants", "metrics", "experiment", "branch")


def read_sweep_toml(path: str | Path) -> SweepSpec:
    path = Path(path)
    data, lines = read_toml(path, "sweep file")
    problems = ProblemList(lines.label)
    for key in data:
        if key not in SWEEP_KEYS:
            problems.add(key, f"unknown key{suggestion(key, SWEEP_KEYS)}", lines.line(key))
    tables = {}
    for name in TABLES:
        value = data.get(name, {})
        if not isinstance(value, dict):
            problems.add(name, "must be a table", lines.line(name))
            value = {}
        tables[name] = value
    for name in ("vary", "metrics"):
        if name not in data:
            problems.add(name, f"missing: a [{name}] table is needed")
    scenario = data.get("scenario")
    if not isinstance(scenario, str):
        problems.add("scenario", "missing: the path of the scenario file (relative to the sweep file)",
                     lines.line("scenario"))
        scenario = None
    return SweepSpec(path.resolve(), lines, scenario, **tables, problems=tuple(problems.items))


_TOP_LEVEL_SCENARIO_KEY = re.compile(r"^[ \t]*(scenario|\"scenario\"|'scenario')[ \t]*=", re.MULTILINE)


def looks_like_sweep(path: str | Path) -> bool:
    """Whether a TOML file is a sweep file (it names a `scenario`, which a scenario file never
    does; top-level keys come before the first table), without parsing it twice."""
    try:
        with open(path, "rb") as source:
            head = source.read(1 << 16).decode("utf-8", errors="replace")
    except OSError:
        return False
    head = head.split("\n[", 1)[0]  # the top-level keys only
    return bool(_TOP_LEVEL_SCENARIO_KEY.search(head))
