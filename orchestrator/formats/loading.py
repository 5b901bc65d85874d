"""Loading a scenario or a sweep from a file of any supported format: front end, then the validator."""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

from ..model.scenario import Scenario
from ..sweep.spec import Sweep
from .scenario_toml import read_scenario_toml
from .ssp_read import is_ssp, read_ssp
from .sweep_toml import read_sweep_toml


def read_scenario_spec(path: str | Path):
    """The spec of a scenario file: TOML, or SSP (archive, .ssd file, or folder)."""
    return read_ssp(path) if is_ssp(path) else read_scenario_toml(path)


def load_scenario(path: str | Path, overrides: Mapping[str, Any] | None = None) -> Scenario:
    """Read and validate a scenario; a ScenarioError lists every problem."""
    from ..validate import validate_scenario

    return validate_scenario(read_scenario_spec(path), overrides)


def load_sweep(path: str | Path) -> Sweep:
    """Read and validate a sweep file and its scenario; a ScenarioError lists every problem."""
    from ..validate import validate_sweep

    return validate_sweep(read_sweep_toml(path))


def parse_scenario(text: str, path: str | Path, overrides: Mapping[str, Any] | None = None) -> Scenario:
    """Validate scenario TOML `text` as if it were the file `path` (relative FMU paths start there)."""
    from ..validate import validate_scenario
    from .scenario_toml import parse_scenario_text

    return validate_scenario(parse_scenario_text(text, path), overrides)
