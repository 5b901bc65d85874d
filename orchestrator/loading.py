"""Loading a scenario or a sweep: a front end (orchestrator.formats) reads the file into a spec,
then the one validator (orchestrator.validate) checks it against the FMUs it names."""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from pathlib import Path
from typing import TYPE_CHECKING, Any

from .formats.fmu_file import fmu_overrides, is_fmu
from .formats.scenario_file import read_scenario_spec
from .model.scenario import Scenario
from .model.spec import ExperimentSpec
from .validate.scenario import validate_scenario

if TYPE_CHECKING:
    from .sweep.spec import Sweep

# The sweep front end and validator, and the TOML parser, are imported by the calls that need them:
# `orchestrator run X.fmu` (a process start, like `fmpy simulate`) loads neither.

__all__ = ["load_scenario", "load_sweep", "parse_scenario", "read_scenario_spec"]


def load_scenario(path: str | Path, overrides: Mapping[str, Any] | None = None,
                  experiment: Mapping[str, Any] | None = None, fmu_tolerance: float | None = None,
                  inputs: str | Path | None = None, kind: str | None = None) -> Scenario:
    """Read and validate a scenario file of any format (or an FMU alone); a ScenarioError lists
    every problem. `experiment` (start, stop, step, or any other [experiment] key) replaces what
    the file says, its values checked like the file's; `fmu_tolerance` replaces every component's
    tolerance (what fmi2SetupExperiment gets); an FMU's `overrides` may leave out the instance name.
    `inputs`: a CSV table feeding an FMU alone's inputs, each column the input it names. `kind`
    ("co-simulation", "model-exchange") replaces every component's: the interface its FMU runs."""
    spec = read_scenario_spec(path)
    if inputs is not None:
        spec = dataclasses.replace(spec, inputs=Path(inputs).resolve())
    if experiment:
        spec = dataclasses.replace(spec, experiment=dataclasses.replace(spec.experiment or ExperimentSpec(),
                                                                        **experiment), options=frozenset(experiment))
    if fmu_tolerance is not None:
        spec = dataclasses.replace(spec, fmu_tolerance=fmu_tolerance)
    if kind is not None:
        spec = dataclasses.replace(spec, components=tuple(dataclasses.replace(c, kind=kind) for c in spec.components))
    if is_fmu(path) and overrides:
        overrides = fmu_overrides(path, dict(overrides))
    return validate_scenario(spec, overrides)


def load_sweep(path: str | Path, experiment: Mapping[str, Any] | None = None) -> Sweep:
    """Read and validate a sweep file and its scenario; a ScenarioError lists every problem.
    `experiment` adds to (and replaces keys of) the sweep file's [experiment] table."""
    from .formats.sweep_toml import read_sweep_toml
    from .validate.sweep import validate_sweep

    spec = read_sweep_toml(path)
    if experiment:
        spec = dataclasses.replace(spec, experiment={**spec.experiment, **experiment})
    return validate_sweep(spec)


def parse_scenario(text: str, path: str | Path, overrides: Mapping[str, Any] | None = None) -> Scenario:
    """Validate scenario TOML `text` as if it were the file `path` (relative FMU paths start there)."""
    from .formats.scenario_toml import parse_scenario_text

    return validate_scenario(parse_scenario_text(text, path), overrides)
