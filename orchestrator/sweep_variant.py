"""One sweep variant, as it runs on a worker: the scenario run and its steady-state metrics.

`run_variant(job)` never raises for the variant's own failure (an FMU error, a stopped run, a
metric that cannot be computed or is not finite): it returns a record with status "failed" and a
one-line message, so that the sweep goes on.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any

from . import metrics as m
from .scenario import Scenario


@dataclass(frozen=True)
class Metric:
    """One `[metrics]` entry of a sweep file."""

    name: str
    kind: str
    signal: str
    window: float
    frequency: float | str | None = None  # fixed Hz, or the name of a swept/derived/constant value
    frequency_of: str | None = None  # the signal whose dominant frequency defines the periods
    reference: str | None = None  # phase_lag_deg: the signal the lag is measured against
    tolerance: float | None = None  # periodic: relative cycle-to-cycle spread allowed


@dataclass(frozen=True)
class VariantJob:
    scenario: Scenario  # with the variant's values and the sweep's experiment applied
    metrics: tuple[Metric, ...]
    values: dict[str, float]  # every swept, derived and constant value (for `frequency = "name"`)
    shipped_fmus: dict[str, str] | None = None  # component -> digest: FMUs from the worker's cache


def ok(values: dict[str, Any]) -> dict[str, Any]:
    return {"status": "ok", "message": "", "metrics": values}


def failed(message: str) -> dict[str, Any]:
    return {"status": "failed", "message": message.splitlines()[0] if message else "failed", "metrics": {}}


def run_variant(job: VariantJob) -> dict[str, Any]:
    from .master import run  # imported in the worker, not when a sweep file is only validated

    try:
        result = run(_with_shipped_fmus(job.scenario, job.shipped_fmus))
    except Exception as exc:  # an FMU that cannot be loaded or initialized: this variant's failure
        return failed(f"{type(exc).__name__}: {exc}")
    if result.stopped is not None:
        return failed(str(result.stopped))  # "run stopped at t = ...: why"
    values = {}
    for metric in job.metrics:
        try:
            value = evaluate(metric, result, job.values)
        except (ValueError, KeyError) as exc:
            return failed(f"metric {metric.name}: {exc}")
        if not math.isfinite(value):
            return failed(f"metric {metric.name} is not finite ({value})")
        values[metric.name] = value
    return ok(values)


def evaluate(metric: Metric, result, values: dict[str, float]) -> float:
    """The metric's value on a Result (a ValueError says why it cannot be computed)."""
    t, x, w = result.time, result[metric.signal], metric.window
    kind = metric.kind
    if kind == "frequency":
        return m.dominant_frequency(t, x, w)
    if kind == "periodic":
        return m.is_periodic(t, x, w, tolerance=metric.tolerance or 0.01)
    if kind == "phase_lag_deg":
        reference = result[metric.reference]
        f = _frequency(metric, result, values, default=reference)
        return m.phase_lag(t, x, reference, f, w)
    f = _frequency(metric, result, values, default=x)
    if kind in ("mean", "mean_abs"):
        mean = m.mean_over_periods(t, x, f, w)
        return abs(mean) if kind == "mean_abs" else mean
    if kind in ("amplitude", "amplitude_deg"):
        amplitude = m.fundamental(t, x, f, w).amplitude
        return math.degrees(amplitude) if kind == "amplitude_deg" else amplitude
    if kind == "ripple":
        return m.ripple(t, x, f, w)
    raise ValueError(f"unknown metric kind {kind!r}")


def _frequency(metric: Metric, result, values: dict[str, float], default) -> float:
    if isinstance(metric.frequency, int | float):
        return float(metric.frequency)
    if isinstance(metric.frequency, str):
        return values[metric.frequency]
    signal = result[metric.frequency_of] if metric.frequency_of else default
    return m.dominant_frequency(result.time, signal, metric.window)


def _with_shipped_fmus(scenario: Scenario, shipped: dict[str, str] | None) -> Scenario:
    """The scenario with each component's FMU replaced by the worker-local copy of its bytes."""
    if not shipped:
        return scenario
    from .executors import shipped_file

    components = {}
    for name, component in scenario.components.items():
        path = shipped_file(shipped[name])
        components[name] = dataclasses.replace(component, fmu=path, model=dataclasses.replace(component.model,
                                                                                           path=path))
    return dataclasses.replace(scenario, components=components)
