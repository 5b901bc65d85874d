"""Which FMI interface a component runs: its `kind` as written, else Co-Simulation where the FMU
has it and Model Exchange where it has only that (the master integrates it). And what else a
component's model carries to its instance: the fmi2SetupExperiment tolerance, where the FMU runs
(`isolation`: "none", in the master's process, or "process", in a worker process of its own:
fmi.isolated) and the experiment's call_timeout."""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from typing import Any

from ..model.fmu import ModelInfo
from ..model.frozen import FrozenMap
from ..model.keys import ISOLATIONS
from ..model.scenario import Component, Scenario, tolerance_problem
from ..model.spec import ComponentSpec

KINDS = {"co-simulation": "CoSimulation", "model-exchange": "ModelExchange"}


def run_as(model: ModelInfo, kind: Any) -> tuple[ModelInfo | None, str | None]:
    """(the model as the component runs it, None), or (None, why it cannot run as asked)."""
    if kind is not None and kind not in KINDS:
        return None, f"kind {kind!r} is none of {', '.join(map(repr, KINDS))}"
    if kind is None:
        kind = "co-simulation" if model.co_simulation else "model-exchange" if model.me is not None else None
    if kind is None:
        if "ScheduledExecution" in model.interfaces:
            return None, "clocks (Scheduled Execution) are not supported"
        return None, "neither Co-Simulation nor Model Exchange (no <CoSimulation> or <ModelExchange> element)"
    if kind == "co-simulation":
        if not model.co_simulation:
            return None, 'no <CoSimulation> element (kind = "model-exchange" runs its Model Exchange interface)'
        return model, None
    if model.me is None:
        return None, "no <ModelExchange> element: it runs as Co-Simulation only"
    return model.as_model_exchange(), None


# ---- where a component's FMU runs, and what else its instance takes from the scenario ------------
def component_model(spec: ComponentSpec, model: ModelInfo, caller_tolerance: float | None
                    ) -> tuple[ModelInfo, float | None, str, list[tuple[str, str]]]:
    """The model a component's instance gets (its setup_tolerance and isolation), its tolerance and
    where that came from (the caller's (--fmu-tolerance) over the file's over the DefaultExperiment's,
    as fmpy passes that), and (key, message) for each of the component's keys that is wrong."""
    problems: list[tuple[str, str]] = []
    written = None
    if spec.tolerance is not None:
        if problem := tolerance_problem(spec.tolerance):
            problems.append(("tolerance", problem))
        else:
            written = float(spec.tolerance)
    tolerance, source = ((caller_tolerance, "option") if caller_tolerance is not None else
                         (written, "scenario") if written is not None else
                         (model.default_experiment["tolerance"], "DefaultExperiment")
                         if "tolerance" in model.default_experiment else (None, "none"))
    isolation = "none" if spec.isolation is None else spec.isolation
    if isolation not in ISOLATIONS:
        problems.append(("isolation", f"must be {' or '.join(map(repr, ISOLATIONS))}, got {isolation!r}"))
        isolation = "none"
    return dataclasses.replace(model, setup_tolerance=tolerance, isolation=isolation), tolerance, source, problems


def call_timeout_problem(value: Any) -> str | None:
    """Why `value` is no call_timeout (seconds > 0, finite), or None."""
    if isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value) and value > 0:
        return None
    return f"must be a finite number of seconds > 0, got {value!r}"


def with_call_timeout(components: Mapping[str, Component], timeout: float) -> dict[str, Component]:
    """The components with the experiment's call_timeout in their models (which instances read)."""
    return {name: c if c.model.call_timeout == timeout else
            dataclasses.replace(c, model=dataclasses.replace(c.model, call_timeout=timeout))
            for name, c in components.items()}


def with_isolation(scenario: Scenario, isolation: str = "process") -> Scenario:
    """The scenario with every component's FMU run so (`--isolate`: "process"), whatever the file says."""
    components = {name: dataclasses.replace(c, model=dataclasses.replace(c.model, isolation=isolation))
                  for name, c in scenario.components.items()}
    return dataclasses.replace(scenario, components=FrozenMap(components))


def carried(scenario: Scenario) -> Scenario:
    """The scenario with its experiment's call_timeout in every component's model: after the
    experiment changed (a sweep's [experiment])."""
    components = with_call_timeout(scenario.components, scenario.experiment.call_timeout)
    return dataclasses.replace(scenario, components=FrozenMap(components))
