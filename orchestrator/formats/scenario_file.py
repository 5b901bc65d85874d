"""Which front end reads a scenario file: SSP (archive, .ssd file or folder) or TOML."""

from __future__ import annotations

from pathlib import Path

from ..model.spec import ScenarioSpec
from .scenario_toml import read_scenario_toml
from .ssp_read import is_ssp, read_ssp


def read_scenario_spec(path: str | Path) -> ScenarioSpec:
    return read_ssp(path) if is_ssp(path) else read_scenario_toml(path)
