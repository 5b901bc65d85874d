"""The co-simulation master: generic over FMUs, Gauss–Seidel (default) or Jacobi.

Three small parts do the work of one communication step, each prebuilt once so that the per-step
path is bare ctypes calls and a few list operations:
  - `Exchange`: one shared ctypes buffer holding every exchanged or recorded Real output, and per
    instance a reader (fmi2GetReal into its slice) and a feed (copy its sources, fmi2SetReal);
  - a stepping policy (`GaussSeidel`, `Jacobi`): in which order instances are fed, stepped, read;
  - `Recorder`: a preallocated numpy array filled with the shared buffer every N steps.
The time grid is t0 + k*h exactly. A step that returns Discard/Error/Fatal, or a non-finite
exchanged or recorded value, stops the run; the rows computed until then are kept.
"""

from __future__ import annotations

import ctypes
import math
import signal
import threading
from contextlib import ExitStack, contextmanager
from dataclasses import dataclass

import numpy as np

from .errors import SimulationStopped
from .fmi import WARNING, FmuInstance, status_name
from .result import Result
from .scenario import Connection, Scenario


def stepping_order(scenario: Scenario) -> list[str]:
    """Components in dependency order (sources first); inside a loop, the first declared goes first."""
    declared = list(scenario.components)
    feeds = {name: {c.source for c in scenario.connections if c.target == name and c.source != name}
             for name in declared}
    order: list[str] = []
    while len(order) < len(declared):
        remaining = [n for n in declared if n not in order]
        waiting = {n: len(feeds[n] - set(order)) for n in remaining}
        order.append(min(remaining, key=lambda n: (waiting[n], declared.index(n))))
    return order


@dataclass
class Failure:
    instance: FmuInstance
    function: str
    status: int


class Exchange:
    """The shared value buffer, its readers and the input feeds."""

    def __init__(self, instances: dict[str, FmuInstance], connections: list[Connection], recorded: list[str]):
        wanted: dict[str, list[str]] = {name: [] for name in instances}
        for dotted in [f"{c.source}.{c.output}" for c in connections] + recorded:
            instance, _, variable = dotted.partition(".")
            if variable not in wanted[instance]:
                wanted[instance].append(variable)
        self.names = [f"{i}.{v}" for i, variables in wanted.items() for v in variables]
        self.index = {name: k for k, name in enumerate(self.names)}
        self.values = (ctypes.c_double * max(1, len(self.names)))()
        self.array = np.frombuffer(self.values, dtype=np.float64)[: len(self.names)]
        self.readers, offset = {}, 0
        for name, variables in wanted.items():
            if variables:
                view = (ctypes.c_double * len(variables)).from_buffer(self.values, offset * 8)
                self.readers[name] = instances[name].real_reader(variables, view)
            offset += len(variables)
        self.feeds = {name: self._feed(instances[name], [c for c in connections if c.target == name])
                      for name in instances}

    def _feed(self, instance: FmuInstance, connections: list[Connection]):
        if not connections:
            return None
        values, buffer = self.values, (ctypes.c_double * len(connections))()
        pairs = [(j, self.index[f"{c.source}.{c.output}"]) for j, c in enumerate(connections)]
        write = instance.real_writer([c.input for c in connections], buffer)

        def feed() -> int:
            for dst, src in pairs:
                buffer[dst] = values[src]
            return write()

        return feed

    def non_finite(self) -> str | None:
        """The first exchanged/recorded variable that is NaN or infinite (None after a false alarm)."""
        bad = np.flatnonzero(~np.isfinite(self.array))
        return self.names[bad[0]] if len(bad) else None


class GaussSeidel:
    """Each instance is fed the newest outputs, stepped and read, in dependency order."""

    def __init__(self, stages):
        self.stages = stages  # (instance, feed or None, do_step, read or None)

    def step(self, t: float, h: float) -> Failure | None:
        for instance, feed, do_step, read in self.stages:
            if feed is not None and (status := feed()) > WARNING:
                return Failure(instance, "fmi2SetReal", status)
            if (status := do_step(t, h, 1)) > WARNING:
                return Failure(instance, "fmi2DoStep", status)
            if read is not None and (status := read()) > WARNING:
                return Failure(instance, "fmi2GetReal", status)
        return None


class Jacobi(GaussSeidel):
    """Every instance is fed the outputs at t, then all are stepped, then all are read."""

    def step(self, t: float, h: float) -> Failure | None:
        for instance, feed, _, _ in self.stages:
            if feed is not None and (status := feed()) > WARNING:
                return Failure(instance, "fmi2SetReal", status)
        for instance, _, do_step, _ in self.stages:
            if (status := do_step(t, h, 1)) > WARNING:
                return Failure(instance, "fmi2DoStep", status)
        for instance, _, _, read in self.stages:
            if read is not None and (status := read()) > WARNING:
                return Failure(instance, "fmi2GetReal", status)
        return None


class Recorder:
    """Copies the shared buffer into a preallocated array every `every` steps; the time column
    is the grid t0 + k*every*h itself, filled in at the end."""

    def __init__(self, exchange: Exchange, n_steps: int, every: int):
        self.every = every
        self.source = exchange.array
        self.data = np.empty((n_steps // every + 1, len(exchange.array)))
        self.rows = 0

    def record(self) -> None:
        self.data[self.rows] = self.source
        self.rows += 1

    def result(self, exchange: Exchange, recorded: list[str], t0: float, h: float,
               stopped: SimulationStopped | None) -> Result:
        table = np.empty((self.rows, 1 + len(recorded)))
        table[:, 0] = t0 + np.arange(self.rows) * (self.every * h)
        table[:, 1:] = self.data[: self.rows][:, [exchange.index[name] for name in recorded]]
        return Result(["time", *recorded], table, stopped)


def run(scenario: Scenario) -> Result:
    """Run the scenario; a run that stops early returns its rows so far and `stopped` set.
    Raises FmiError only if an FMU cannot be instantiated or initialized."""
    exp = scenario.experiment
    recorded = scenario.recorded_variables()
    every = round(scenario.record_interval / exp.step) if scenario.record_interval else 1
    with ExitStack() as cleanup:
        instances = {}
        for name in stepping_order(scenario) if exp.algorithm == "gauss-seidel" else list(scenario.components):
            component = scenario.components[name]
            instances[name] = cleanup.enter_context(FmuInstance(name, component.model))
            instances[name].open(exp.start, exp.stop)
            instances[name].set_values(component.parameters)
        exchange = Exchange(instances, scenario.connections, recorded)
        stages = [(inst, exchange.feeds[name], inst.stepper(), exchange.readers.get(name))
                  for name, inst in instances.items()]
        _initialize(stages, exp.start)
        policy = (GaussSeidel if exp.algorithm == "gauss-seidel" else Jacobi)(stages)
        recorder = Recorder(exchange, exp.n_steps, every)
        stopped = _loop(policy, exchange, recorder, exp.start, exp.step, exp.n_steps)
        return recorder.result(exchange, recorded, exp.start, exp.step, stopped)


def _initialize(stages, start: float) -> None:
    """Initialization mode: propagate values through feedthrough chains (loops were refused, so
    one pass per instance suffices), then leave it."""
    for instance, *_ in stages:
        instance.enter_initialization_mode()
    for _ in stages:
        for instance, feed, _, read in stages:
            for function, call in (("fmi2SetReal", feed), ("fmi2GetReal", read)):
                if call is not None and (status := call()) > WARNING:
                    raise instance.failure(function, status, start)
    for instance, *_ in stages:
        instance.exit_initialization_mode()
    for instance, _, _, read in stages:
        if read is not None and (status := read()) > WARNING:
            raise instance.failure("fmi2GetReal", status, start)


def _loop(policy, exchange: Exchange, recorder: Recorder, t0: float, h: float, n_steps: int):
    values, dot, isfinite = exchange.array, exchange.array.dot, math.isfinite
    step, record, every = policy.step, recorder.record, recorder.every
    if not isfinite(dot(values)) and (bad := exchange.non_finite()):  # NaN/inf anywhere makes v.v non-finite
        return _non_finite(exchange, bad, t0)
    record()
    with _sigint_as_flag() as interrupted:  # Ctrl-C must not raise inside an FMU's own code
        for k in range(1, n_steps + 1):
            t = t0 + (k - 1) * h
            failure = step(t, h)
            if failure is not None:
                return _stopped(failure, t, h)
            if not isfinite(dot(values)) and (bad := exchange.non_finite()):
                return _non_finite(exchange, bad, t0 + k * h)
            if k % every == 0:
                record()
            if interrupted:
                return _interrupted(t0 + k * h)
    return None


@contextmanager
def _sigint_as_flag():
    """During the loop, SIGINT appends to the yielded list instead of raising KeyboardInterrupt
    (which pythonfmu would turn into fmi2Fatal mid-step); outside the main thread, a no-op."""
    flag: list[int] = []
    if threading.current_thread() is not threading.main_thread():
        yield flag
        return
    previous = signal.signal(signal.SIGINT, lambda signum, frame: flag.append(signum))
    try:
        yield flag
    finally:
        signal.signal(signal.SIGINT, previous)


def _interrupted(t: float) -> SimulationStopped:
    stop = SimulationStopped(f"run interrupted at t = {t:g} s")
    stop.instance, stop.variable, stop.time, stop.status = None, None, t, "interrupted"
    return stop


def _non_finite(exchange: Exchange, bad: str, t: float) -> SimulationStopped:
    stop = SimulationStopped(f"run stopped at t = {t:g} s: {bad} = {exchange.array[exchange.index[bad]]} "
                             "(non-finite output)")
    stop.instance, _, stop.variable = bad.partition(".")
    stop.time, stop.status = t, "non-finite"
    return stop


def _stopped(failure: Failure, t: float, h: float) -> SimulationStopped:
    error = failure.instance.failure(failure.function, failure.status, t)
    stop = SimulationStopped(f"run stopped at t = {t:g} s: {failure.instance.name}: {failure.function} returned "
                             f"{status_name(failure.status)} in the step from t = {t:g} s to {t + h:g} s"
                             + (f": {error.detail}" if error.detail else ""))
    stop.instance, stop.variable, stop.time, stop.status = failure.instance.name, None, t, error.status
    return stop
