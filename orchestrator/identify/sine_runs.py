"""Sine experiments on any scenario: one free input driven by the master, steady state detected.

The drive is the master's own (`master.drive`), not a source block: before each step from t to
t + h the input is set to the value held over that step, u = a sin(2 pi f (t + h/2)) / sinc(pi f h),
so that the held staircase has exactly a sin(2 pi f t) as its fundamental (no half-step lag, no
gain loss), and the first `ramp_periods` periods rise along a raised cosine (a soft start hardly
excites the free modes, which an undamped plant never loses; when a run is lengthened because the
response has not settled, the ramp and the compared windows lengthen with it). Each frequency is one job on the
sweep executors (local pool or Dask); a job lengthens its run until the fundamental settles
(`steady_state.measure_sine_response`).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Iterable
from dataclasses import dataclass

from ..errors import OrchestratorError, UserError
from ..model.scenario import Scenario
from .steady_state import SettleCriteria, SineResponse, measure_sine_response

DEFAULT_CRITERIA = SettleCriteria(periods=10, window="hann", grow_windows=True, max_time=240.0)
RAMP_PERIODS = 10.0


@dataclass(frozen=True)
class SineDrive:
    """u(t) = a ramp(t) sin(2 pi f t) as values held over each step (see the module's docstring)."""

    amplitude: float
    frequency: float
    ramp_periods: float = RAMP_PERIODS
    start: float = 0.0  # s, the experiment's start: t counts from there

    def __call__(self, t: float, h: float) -> float:
        omega = 2 * math.pi * self.frequency
        mid = t - self.start + 0.5 * h
        x = math.pi * self.frequency * h
        scale = x / math.sin(x) if x > 0 else 1.0  # 1/sinc: the staircase's fundamental is the sine
        ramp = self.ramp_periods / self.frequency
        envelope = 1.0 if mid >= ramp else 0.5 - 0.5 * math.cos(math.pi * mid / ramp)
        return self.amplitude * scale * envelope * math.sin(omega * mid)


@dataclass(frozen=True)
class SineExperiment:
    scenario: Scenario  # recording only the outputs, every step
    input: str  # "instance.input", driven
    outputs: tuple[str, ...]  # "instance.variable", measured
    criteria: SettleCriteria = DEFAULT_CRITERIA
    ramp_periods: float = RAMP_PERIODS
    shipped_fmus: dict[str, str] | None = None  # component -> digest, for Dask workers
    means: tuple[str, ...] = ()  # "instance.variable", only averaged (steady_state.SineResponse.means)

    def first_stop(self, frequency: float) -> float:
        """Ramp, then a settling stretch and the two windows (as long as the ramp each)."""
        return (self.ramp_periods + 4 * self.criteria.periods) / frequency


def sine_experiment(scenario: Scenario, input_name: str, outputs: Iterable[str],
                    criteria: SettleCriteria = DEFAULT_CRITERIA, ramp_periods: float = RAMP_PERIODS,
                    means: Iterable[str] = ()) -> SineExperiment:
    """Checked: the input a free Real input, every output (and signal averaged) a Real variable of the scenario."""
    from ..master.drive import drive_problems

    outputs, means = tuple(outputs), tuple(m for m in means if m not in outputs)
    problems = [f"--input {p}" for p in drive_problems(scenario, [input_name])]
    for dotted in outputs + means:
        instance, _, name = dotted.partition(".")
        component = scenario.components.get(instance)
        var = component.model.variables.get(name) if component is not None else None
        if var is None or var.type not in ("Real", "Float64") or var.shape:  # FMI 3 Float64: an FMI 2 Real
            problems.append(f"--output {dotted}: no Real (or FMI 3 Float64) variable of that name in {scenario.label}")
    if not outputs:
        problems.append("at least one --output is needed")
    if problems:
        raise UserError(problems)
    recording = dataclasses.replace(scenario, record=outputs + means, record_interval=None)
    return SineExperiment(recording, input_name, outputs, criteria, ramp_periods, means=means)


@dataclass(frozen=True)
class PointJob:
    experiment: SineExperiment
    frequency: float  # Hz
    amplitude: float


def _simulate(experiment: SineExperiment, amplitude: float):
    from ..master import run
    from ..sweep.variant import _with_shipped_fmus

    base = _with_shipped_fmus(experiment.scenario, experiment.shipped_fmus)
    start, step = base.experiment.start, base.experiment.step

    def simulate(frequency: float, stop: float):
        n = max(1, math.ceil(stop / step - 1e-9))
        scenario = base.with_experiment(stop=start + n * step)
        # the ramp lengthens with the run: a longer soft start excites free modes nearer f less
        ramp = experiment.ramp_periods * max(1.0, stop / experiment.first_stop(frequency))
        drive = SineDrive(amplitude, frequency, ramp, start)
        result = run(scenario, drives={experiment.input: drive}, estimate=False)
        if result.stopped is not None:
            raise result.stopped
        return result.time - start, {name: result[name] for name in experiment.outputs + experiment.means}

    return simulate


def run_point(job: PointJob) -> SineResponse | str:
    """The steady response at one frequency, or the one-line reason it could not be measured."""
    experiment = job.experiment
    try:
        return measure_sine_response(_simulate(experiment, job.amplitude), job.frequency, experiment.outputs,
                                     input_amplitude=job.amplitude, criteria=experiment.criteria,
                                     first_stop=experiment.first_stop(job.frequency), means=experiment.means)
    except Exception as exc:  # the point's own failure: reported in its row, the others go on
        said = str(exc).splitlines()[0] if str(exc) else ""
        kind = "" if isinstance(exc, OrchestratorError) else f"{type(exc).__name__}: "  # ours say what they are
        return f"{job.frequency:g} Hz: {kind}{said}"


def measure_points(experiment: SineExperiment, points, executor) -> dict[tuple[float, float], SineResponse | str]:
    """run_point for every (frequency, amplitude) on `executor` (map_unordered): its SineResponse,
    or why it failed, by (frequency, amplitude)."""
    jobs = {f"{f!r}@{a!r}": PointJob(experiment, float(f), float(a)) for f, a in points}
    found = {}
    for key, outcome in executor.map_unordered(run_point, jobs):
        job = jobs[key]
        if not isinstance(outcome, SineResponse | str):  # a WorkerLost
            outcome = f"{job.frequency:g} Hz: {outcome.message}"
        found[(job.frequency, job.amplitude)] = outcome
    return found
