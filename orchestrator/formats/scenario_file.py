"""Which front end reads a scenario file: SSP (archive, .ssd file or folder), TOML, or an FMU alone."""

from __future__ import annotations

from pathlib import Path

from ..model.spec import ScenarioSpec
from .fmu_file import is_fmu, read_fmu_spec
from .scenario_toml import read_scenario_toml
from .ssp_read import is_ssp, read_ssp


def read_scenario_spec(path: str | Path) -> ScenarioSpec:
    if is_fmu(path):
        return read_fmu_spec(path)
    return read_ssp(path) if is_ssp(path) else read_scenario_toml(path)
