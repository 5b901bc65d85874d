"""The start, stop and step of a run that neither the scenario (or the caller) nor the FMUs'
DefaultExperiments give: those of `fmpy.simulate_fmu`, so that `orchestrator run X.fmu` runs what
`fmpy simulate X.fmu` runs. Start 0; stop start + 1; communication step fmpy's output interval for
the run (`auto_interval`: 500 to 1000 steps of 1, 2, 4 or 5 times a power of ten), made a whole
division of the run where it is none. A DefaultExperiment's stepSize is taken as it is (fmpy
doubles it until the run has at most 1000 steps). Without one, an FMI 3 FMU's fixedInternalStepSize
is the step, doubled as fmpy doubles it, where that divides the run into whole steps."""

from __future__ import annotations

import math

from ..fmi.model_description import fmpy_output_interval
from ..model.scenario import STEP_TOLERANCE

KEYS = ("start", "stop", "step")
ATTRIBUTES = ("startTime", "stopTime", "stepSize")  # the DefaultExperiment's names of KEYS


def fill_defaults(times: dict[str, float | None]) -> tuple[float, float, float, dict[str, str]]:
    """(start, stop, step) with the None ones filled in, and {key: the value taken and why} for
    each one filled."""
    chosen = {}
    start, stop, step = times["start"], times["stop"], times["step"]
    if start is None:
        start, chosen["start"] = 0.0, "start 0 s"
    if stop is None:
        stop = start + 1.0
        chosen["stop"] = f"stop {stop:g} s (start + 1)"
    if step is None:
        step, chosen["step"] = default_step(stop - start)
    return start, stop, step, chosen


def default_step(span: float) -> tuple[float, str]:
    """(fmpy's communication step for a run of `span` seconds, how it was chosen)."""
    if not (math.isfinite(span) and span > 0):  # the stop is refused: any step will do
        return 1.0, "step 1 s"
    interval = fmpy_output_interval(span)
    steps = span / interval
    if abs(steps - round(steps)) <= STEP_TOLERANCE * steps:
        return interval, f"step {interval:g} s (fmpy's auto_interval: {round(steps)} steps)"
    whole = max(1, round(steps))  # the master runs whole numbers of steps only
    return span / whole, f"step {span / whole:.6g} s (fmpy's auto_interval {interval:g} s, evened to {whole} steps)"


def fixed_step_default(span: float, fixed: float) -> float | None:
    """fmpy's communication step from a fixedInternalStepSize: `fixed`, doubled while the run has
    more than 1000 steps; None where a step so found does not divide the run into whole steps."""
    if not (math.isfinite(span) and span > 0 and math.isfinite(fixed) and fixed > 0):
        return None
    step = fixed
    while span / step > 1000:
        step *= 2
    steps = span / step
    return step if abs(steps - round(steps)) <= STEP_TOLERANCE * steps else None


def default_note(label: str, chosen: dict[str, str], alone: bool) -> str | None:
    """The `note:` text stating the defaults taken, or None where only the start was (0, as a
    scenario's [experiment] documents it)."""
    if not chosen.keys() & {"stop", "step"}:
        return None
    names = ATTRIBUTES if alone else KEYS
    missing = "/".join(name for key, name in zip(KEYS, names, strict=True) if key in chosen)
    where = "its DefaultExperiment gives no" if alone else "neither [experiment] nor any FMU's DefaultExperiment gives"
    values = list(chosen.values())
    listed = values[0] if len(values) == 1 else f"{', '.join(values[:-1])} and {values[-1]}"
    return f"{label}: {where} {missing}: {listed}, as fmpy simulate takes them"
