"""The scenario model: what a co-simulation is, independent of the file it was written in.

Front ends (`orchestrator.formats`) turn files into a `ScenarioSpec` (what the file says, with
where it says it); `orchestrator.validate` checks a spec against the FMUs it names and returns a
frozen `Scenario`. Overrides (`Scenario.with_overrides`, `Scenario.with_experiment`) are applied
to the objects, never by re-reading a file.
"""

from .fmu import ModelInfo, Variable
from .problems import Problem, ProblemList
from .scenario import Component, Connection, Experiment, Scenario
from .spec import ComponentSpec, ExperimentSpec, RecordSpec, ScenarioSpec

__all__ = [
    "Component", "ComponentSpec", "Connection", "Experiment", "ExperimentSpec", "ModelInfo", "Problem",
    "ProblemList", "RecordSpec", "Scenario", "ScenarioSpec", "Variable",
]
