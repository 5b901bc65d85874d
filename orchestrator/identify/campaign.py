"""A frequency-response campaign: a grid of sine experiments, a second amplitude at the grid points
(nonlinearity), and each output's peaks and dips located between the points and refined with new
experiments near them (`features.refine`), all on one executor."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from .features import Feature, find_features, refine
from .sine_runs import SineExperiment, measure_points
from .steady_state import SineResponse

REFINE_RTOL = 1e-4  # relative uncertainty of a feature's location to stop at
REFINE_PASSES = 6  # at most; each pass is 3 experiments


@dataclass
class Campaign:
    experiment: SineExperiment
    amplitude: float
    check_amplitude: float | None
    grid: tuple[float, ...]
    points: dict[float, SineResponse] = field(default_factory=dict)  # at `amplitude`: grid and refinement
    check: dict[float, SineResponse] = field(default_factory=dict)  # at `check_amplitude`, grid points
    failures: dict[float, str] = field(default_factory=dict)
    features: dict[str, list[Feature]] = field(default_factory=dict)  # per output, ascending
    notes: list[str] = field(default_factory=list)  # features that could not be refined, and why

    def response(self, name: str, frequencies=None) -> tuple[np.ndarray, np.ndarray]:
        """(f, complex H) of output `name` over the measured points (default: all), ascending."""
        f = np.array(sorted(self.points if frequencies is None else frequencies))
        return f, np.array([self.points[x].outputs[name].response for x in f.tolist()])

    def mean(self, name: str) -> tuple[np.ndarray, np.ndarray]:
        """(f, mean of the averaged signal `name`) over the measured points, ascending."""
        f = np.array(sorted(self.points))
        return f, np.array([self.points[x].means[name] for x in f.tolist()])

    def amplitude_change(self, name: str, frequency: float) -> float:
        """|H(2nd amplitude) - H(amplitude)| / |H(amplitude)| at a grid point (nan if not measured)."""
        if frequency not in self.check or frequency not in self.points:
            return math.nan
        first = self.points[frequency].outputs[name].response
        return abs(self.check[frequency].outputs[name].response - first) / abs(first)

    def settled_between(self, name: str, lo: float, hi: float) -> bool:
        return all(r.outputs[name].settled for f, r in self.points.items() if lo <= f <= hi)


def grid(band: tuple[float, float], points: int) -> tuple[float, ...]:
    """`points` frequencies spaced evenly in log f over the band (Hz)."""
    return tuple(float(f) for f in np.geomspace(band[0], band[1], points))


def run_campaign(experiment: SineExperiment, frequencies, amplitude: float, check_amplitude: float | None,
                 executor, rtol: float = REFINE_RTOL, passes: int = REFINE_PASSES) -> Campaign:
    campaign = Campaign(experiment, amplitude, check_amplitude, tuple(sorted(float(f) for f in frequencies)))
    wanted = [(f, amplitude) for f in campaign.grid]
    if check_amplitude:
        wanted += [(f, check_amplitude) for f in campaign.grid]
    for (f, a), outcome in measure_points(experiment, wanted, executor).items():
        if isinstance(outcome, str):
            campaign.failures.setdefault(f, outcome)
        else:
            (campaign.points if a == amplitude else campaign.check)[f] = outcome
    measured = [f for f in campaign.grid if f in campaign.points]
    for name in experiment.outputs:
        campaign.features[name] = _located(campaign, name, measured, executor, rtol, passes)
    return campaign


def _located(campaign: Campaign, name: str, measured: list[float], executor, rtol: float, passes: int) -> list[Feature]:
    settled = [f for f in measured if campaign.points[f].outputs[name].settled]
    if len(settled) < len(measured):
        campaign.notes.append(f"{name}: {len(measured) - len(settled)} grid points did not settle; features "
                              "are located without them")
    if len(settled) < 3:
        campaign.notes.append(f"{name}: fewer than 3 settled grid points, no features")
        return []
    f, h = campaign.response(name, settled)
    noise = campaign.experiment.criteria.amplitude_rtol
    located = []
    # a dip twice as deep as the settle tolerance counts (a long chain's anti-resonance is shallow)
    for feature in find_features(f, h, min_prominence=2 * noise, noise=noise):
        try:
            located.append(refine(feature, _measure(campaign, name, executor), rtol=rtol, max_passes=passes,
                                  min_passes=min(2, passes)) if passes else feature)
        except (RuntimeError, ValueError) as exc:
            campaign.notes.append(f"{name}: {feature.kind} near {feature.frequency:.4g} Hz not refined: {exc}")
            located.append(feature)
    return located


def _measure(campaign: Campaign, name: str, executor):
    """refine's measure(f) -> complex H of `name`, each point an experiment (kept in the campaign)."""
    def measure(frequencies: np.ndarray) -> np.ndarray:
        new = [float(f) for f in frequencies if float(f) not in campaign.points]
        for (f, _), outcome in measure_points(campaign.experiment, [(f, campaign.amplitude) for f in new],
                                              executor).items():
            if isinstance(outcome, str):
                campaign.failures[f] = outcome
                raise RuntimeError(outcome)
            campaign.points[f] = outcome
        # an unsettled gain (next to an undamped pole) would mislead the vertex: nan, left out by refine
        return np.array([campaign.points[float(f)].outputs[name].response
                         if campaign.points[float(f)].outputs[name].settled else np.nan for f in frequencies])

    return measure
