"""The steady-state response of a run to a sine input, found by running longer until it settles.

The caller supplies `simulate(f, stop_time) -> (t, {name: y})`: a run from rest driven by
u = a sin(2 pi f t) (or by any sine, when a recorded `reference` signal names it). Each output's
fundamental (projection over whole periods, `orchestrator.analysis.metrics.phasor`) over the last
`periods` periods is compared with that over the `periods` before; while amplitude or phase still
move by more than the tolerances the run is repeated `growth` times longer, up to `max_time`,
after which the last values are reported with `settled = False`.

Phases are in degrees, of the output relative to the input, in (-180, 180]; `unwrap_degrees`
makes a curve of them continuous across a frequency grid.
"""

from __future__ import annotations

import cmath
import math
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass, field, replace

import numpy as np

from orchestrator.analysis.metrics import mean_over_periods, phasor

WINDOWS = ("rect", "hann")
Simulate = Callable[[float, float], tuple[np.ndarray, Mapping[str, np.ndarray]]]


@dataclass(frozen=True)
class SettleCriteria:
    """When the fundamental counts as steady, and how long to try."""

    amplitude_rtol: float = 1e-3  # relative change of the amplitude between the two windows
    phase_atol_deg: float = 0.1  # change of the phase between the two windows
    amplitude_atol: float = 0.0  # changes below this (output units) count as steady: signals near 0
    periods: int = 5  # periods in each of the two windows compared
    harmonics: int = 5  # distortion counts harmonics 2..harmonics
    growth: float = 2.0  # each new run is this much longer than the last
    max_time: float = 120.0  # s, the longest run before giving up
    # "rect": plain projection over the whole periods; "hann": the same periods tapered by a raised
    # cosine, so that a free mode that never decays (an undamped plant) leaks ~1/(df T)^3, not ~1/(df T)
    window: str = "rect"
    # the windows lengthen with the run (same share of it): a transient decays further AND the
    # leakage of free modes an undamped plant keeps forever shrinks
    grow_windows: bool = False

    def __post_init__(self):
        if self.window not in WINDOWS:
            raise ValueError(f"window must be one of {', '.join(WINDOWS)}, got {self.window!r}")
        if not (self.periods >= 1 and self.harmonics >= 1 and self.growth > 1 and self.max_time > 0):
            raise ValueError(f"meaningless settle criteria: {self}")


@dataclass(frozen=True)
class OutputResponse:
    """One output's steady sine response."""

    amplitude: float  # of the fundamental, in the output's unit
    gain: float  # amplitude over the input amplitude
    phase_deg: float  # of the output relative to the input, in (-180, 180]
    settled: bool
    amplitude_change: float  # relative, last window vs the one before
    phase_change_deg: float  # last window vs the one before
    distortion: float  # RMS of harmonics 2..N over the fundamental

    @property
    def response(self) -> complex:
        """The complex frequency response, gain * exp(j phase)."""
        return self.gain * cmath.exp(1j * math.radians(self.phase_deg))


@dataclass(frozen=True)
class SineResponse:
    frequency: float  # Hz
    stop_time: float  # s, length of the run the values come from
    runs: int  # how many runs it took
    outputs: dict[str, OutputResponse]
    # signals only averaged (e.g. a swimmer's speed), over the last window of the last run; they
    # take no part in the settle test (a mean has no fundamental to settle)
    means: dict[str, float] = field(default_factory=dict)

    @property
    def settled(self) -> bool:
        return all(o.settled for o in self.outputs.values())


def _window(t: np.ndarray, y: np.ndarray, end: float, span: float) -> tuple[np.ndarray, np.ndarray]:
    """Samples from the last one at or before `end` back to the last one at least `span` before it
    (so that `phasor` finds exactly span * f whole periods ending at a sample)."""
    last = int(np.searchsorted(t, end + 1e-12 * max(1.0, abs(end)), side="right"))
    start = t[last - 1] - span * (1 + 1e-12)
    first = max(int(np.searchsorted(t, start, side="right")) - 1, 0)
    return t[first:last], y[first:last]


def _harmonics(t: np.ndarray, y: np.ndarray, f: float, count: int, window: str = "rect") -> np.ndarray:
    """Complex amplitudes of harmonics 1..count of f (signal ~ Re(X_k exp(j 2 pi k f t)))."""
    if window == "rect":
        return np.array([phasor(t, y, k * f) for k in range(1, count + 1)])
    # the window spans whole periods ending at the last sample (as phasor's), so it is exact for k f
    start = t[-1] - math.floor((t[-1] - t[0]) * f * (1 + 1e-9)) / f
    keep = t >= start
    t, y = t[keep], y[keep]
    taper = 1.0 - np.cos(2 * np.pi * (t - start) / (t[-1] - start))  # ~0 over the partial first interval
    weight = np.trapezoid(taper, t)
    return np.array([2.0 * np.trapezoid(taper * y * np.exp(-2j * np.pi * k * f * t), t) / weight
                     for k in range(1, count + 1)])


def _wrap_deg(angle: float) -> float:
    wrapped = (angle + 180.0) % 360.0 - 180.0
    return 180.0 if wrapped == -180.0 else wrapped


def _output_response(t, y, f: float, input_phasor: complex, criteria: SettleCriteria) -> OutputResponse:
    span = criteria.periods / f
    last = _harmonics(*_window(t, y, t[-1], span), f, criteria.harmonics, criteria.window)
    previous = _harmonics(*_window(t, y, t[-1] - span, span), f, 1, criteria.window)[0]
    amplitude, before = abs(last[0]), abs(previous)
    change = abs(amplitude - before) / amplitude if amplitude > 0 else math.inf
    phase_change = _wrap_deg(math.degrees(cmath.phase(last[0]) - cmath.phase(previous))) if amplitude > 0 else 0.0
    small = abs(amplitude - before) <= criteria.amplitude_atol
    steady = (small or change <= criteria.amplitude_rtol) and \
        (amplitude <= criteria.amplitude_atol or abs(phase_change) <= criteria.phase_atol_deg)
    response = last[0] / input_phasor
    distortion = float(np.sqrt(np.sum(np.abs(last[1:]) ** 2)) / amplitude) if amplitude > 0 else math.inf
    return OutputResponse(amplitude, abs(response), _wrap_deg(math.degrees(cmath.phase(response))), bool(steady),
                          change, phase_change, distortion)


def _responses(t, signals: Mapping[str, np.ndarray], names, f, input_amplitude, reference, criteria):
    t = np.asarray(t, dtype=float)
    if t[-1] - t[0] < 2 * criteria.periods / f * (1 - 1e-9):
        raise ValueError(f"a run of {t[-1] - t[0]:g} s holds fewer than 2 x {criteria.periods} periods of {f:g} Hz")
    if reference is None:  # u = a sin(w t) = Re(-j a exp(j w t))
        input_phasor = -1j * input_amplitude
    else:
        input_phasor = complex(_harmonics(*_window(t, np.asarray(signals[reference], float), t[-1],
                                                   criteria.periods / f), f, 1, criteria.window)[0])
    return {name: _output_response(t, np.asarray(signals[name], dtype=float), f, input_phasor, criteria)
            for name in names}


def _run_lengths(first: float, criteria: SettleCriteria) -> Iterable[float]:
    """first, first*growth, ... and finally max_time itself."""
    stop = min(first, criteria.max_time)
    while True:
        yield stop
        if stop >= criteria.max_time:
            return
        stop = min(stop * criteria.growth, criteria.max_time)


def measure_sine_response(simulate: Simulate, frequency: float, outputs: Iterable[str] | None = None, *,
                          input_amplitude: float = 1.0, reference: str | None = None,
                          criteria: SettleCriteria = SettleCriteria(), first_stop: float | None = None,
                          means: Iterable[str] = ()) -> SineResponse:
    """The steady response at `frequency` (Hz) of `outputs` (default: every signal but the reference).

    Gains are over `input_amplitude` (the a of u = a sin(2 pi f t)), or over the fundamental of the
    recorded `reference` signal when one is named. The first run lasts `first_stop` (default
    4 x periods periods: a transient as long as the two windows). `means` are signals whose mean
    over the whole periods of the last window is reported (not in the settle test)."""
    if not (math.isfinite(frequency) and frequency > 0):
        raise ValueError(f"frequency must be a finite value > 0 Hz, got {frequency!r}")
    first_stop = 4 * criteria.periods / frequency if first_stop is None else first_stop
    responses, runs, stop, averaged = {}, 0, first_stop, {}
    means = list(means)
    for stop in _run_lengths(first_stop, criteria):
        t, signals = simulate(frequency, stop)
        names = [n for n in signals if n != reference and n not in means] if outputs is None else list(outputs)
        used = criteria
        if criteria.grow_windows:
            used = replace(criteria, periods=max(criteria.periods, math.floor(criteria.periods * stop / first_stop)))
        responses, runs = _responses(t, signals, names, frequency, input_amplitude, reference, used), runs + 1
        averaged = {n: mean_over_periods(t, signals[n], frequency, used.periods / frequency) for n in means}
        if all(r.settled for r in responses.values()):
            break
    return SineResponse(frequency, stop, runs, responses, averaged)


@dataclass(frozen=True)
class FrequencyResponse:
    """Steady sine responses on a frequency grid, ascending."""

    responses: tuple[SineResponse, ...]

    @property
    def frequencies(self) -> np.ndarray:
        return np.array([r.frequency for r in self.responses])

    def gain(self, name: str) -> np.ndarray:
        return np.array([r.outputs[name].gain for r in self.responses])

    def phase_deg(self, name: str, reference_deg: float = 0.0) -> np.ndarray:
        """Continuous across the grid (see unwrap_degrees)."""
        return unwrap_degrees([r.outputs[name].phase_deg for r in self.responses], reference_deg)

    def complex(self, name: str) -> np.ndarray:
        return np.array([r.outputs[name].response for r in self.responses])

    def settled(self, name: str) -> np.ndarray:
        return np.array([r.outputs[name].settled for r in self.responses])

    def distortion(self, name: str) -> np.ndarray:
        return np.array([r.outputs[name].distortion for r in self.responses])

    def merged(self, other: FrequencyResponse) -> FrequencyResponse:
        """Both sets of points, ascending (a point of `other` replaces one at the same frequency)."""
        by_f = {r.frequency: r for r in self.responses} | {r.frequency: r for r in other.responses}
        return FrequencyResponse(tuple(by_f[f] for f in sorted(by_f)))


def measure_frequency_response(simulate: Simulate, frequencies: Iterable[float], outputs: Iterable[str] | None = None,
                               **options) -> FrequencyResponse:
    """measure_sine_response at each frequency (Hz); options as there."""
    names = None if outputs is None else list(outputs)
    points = [measure_sine_response(simulate, float(f), names, **options) for f in sorted(frequencies)]
    return FrequencyResponse(tuple(points))


def unwrap_degrees(phase_deg, reference_deg: float = 0.0) -> np.ndarray:
    """Phases (degrees) made continuous along the grid (no step above 180 degrees), the whole curve
    then shifted by a multiple of 360 so that its first point lies within 180 degrees of
    `reference_deg` (0: a response that starts in phase at the lowest frequency)."""
    unwrapped = np.unwrap(np.asarray(phase_deg, dtype=float), period=360.0)
    if unwrapped.size == 0:
        return unwrapped
    turns = np.round((unwrapped[0] - reference_deg) / 360.0)
    return unwrapped - 360.0 * turns
