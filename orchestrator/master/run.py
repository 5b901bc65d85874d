"""`run(scenario)`: instantiate every FMU, initialize, loop, return the Result."""

from __future__ import annotations

from collections.abc import Mapping
from contextlib import ExitStack

from ..errors import Interrupted
from ..fmi import FmuInstance, Status
from ..model.graph import stepping_order
from ..model.scenario import Scenario
from ..results import EndedBy, Result
from ..signals import stop_signals_as_flag
from .drive import Drive, Driven, DriveWriters, checked
from .exchange import Exchange
from .loop import time_loop
from .policies import POLICIES
from .recorder import Recorder


def run(scenario: Scenario, progress=None, drives: Mapping[str, Drive] | None = None) -> Result:
    """Run the scenario; a run that stops early (an FMU's failure, Ctrl-C in the loop) returns its
    rows so far with `stopped` set; one that an FMU ended (fmi2Terminated) ends normally, with its
    last row at that time and `ended_by` set. Raises FmiError if an FMU cannot be instantiated or
    initialized, Interrupted on Ctrl-C before the loop. `progress`, if given, has `start(n_steps)`
    and is called with the number of steps done every so often. `drives` sets free inputs from
    functions of time (see master.drive)."""
    drives = checked(scenario, drives)
    exp = scenario.experiment
    recorded = scenario.recorded_variables()
    every = round(scenario.record_interval / exp.step) if scenario.record_interval else 1
    names = list(scenario.components)
    order = stepping_order(names, scenario.connections) if exp.algorithm == "gauss-seidel" else names
    with stop_signals_as_flag() as interrupted, ExitStack() as cleanup:
        instances = {}
        for name in order:
            component = scenario.components[name]
            instance = cleanup.enter_context(FmuInstance(name, component.model))
            instances[name] = instance
            instance.open(exp.start, exp.stop)
            _stop_if(interrupted, f"while setting up {name}")
            instance.set_values(component.parameters)
            _stop_if(interrupted, f"while setting up {name}")
        exchange = Exchange(instances, scenario.connections, recorded)
        stages = [(inst, exchange.feeds[name], inst.stepper(), exchange.readers.get(name))
                  for name, inst in instances.items()]
        writers = DriveWriters(instances, drives)
        if (failure := writers.write(exp.start, 0.0)) is not None:
            raise failure.instance.failure(failure.function, failure.status, exp.start)
        _initialize(stages, exp.start)
        _stop_if(interrupted, "during initialization")
        recorder = Recorder(exchange, exp.n_steps, every)
        if progress is not None:
            progress.start(exp.n_steps)
        policy = POLICIES[exp.algorithm](stages)
        policy = Driven(policy, writers) if drives else policy
        stopped = time_loop(policy, exchange, recorder, exp.start, exp.step, exp.n_steps, interrupted, progress)
        ended_by = stopped if isinstance(stopped, EndedBy) else None
        result = recorder.result(exchange, recorded, exp.start, exp.step, None if ended_by else stopped)
        result.ended_by = ended_by
        return result


def _stop_if(interrupted: list, when: str) -> None:
    if interrupted:
        raise Interrupted(f"run interrupted {when}; nothing was computed")


def _initialize(stages, start: float) -> None:
    """Initialization mode: propagate values through feedthrough chains (loops were refused, so
    one pass per instance suffices), then leave it."""
    for instance, *_ in stages:
        instance.enter_initialization_mode()
    for _ in stages:
        for instance, feed, _, read in stages:
            for function, call in (("fmi2SetReal", feed), ("fmi2GetReal", read)):
                if call is not None and (status := call()) > Status.WARNING:
                    raise instance.failure(getattr(call, "function", function), status, start)
    for instance, *_ in stages:
        instance.exit_initialization_mode()
    for instance, _, _, read in stages:
        if read is not None and (status := read()) > Status.WARNING:
            raise instance.failure(getattr(read, "function", "fmi2GetReal"), status, start)
