"""design-cpg's steps: the measured response (new sine experiments, or a frequency_response.csv),
its first anti-resonance, the RIO + W design, the closed loop co-simulated with and without W,
and design.md."""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from orchestrator.analysis.metrics import dominant_frequency, mean_over_periods
from orchestrator.files import atomic_write
from orchestrator.identify.features import Feature, find_features
from orchestrator.identify.interpolant import ResponseInterpolant
from orchestrator.loading import parse_scenario
from orchestrator.model.scenario import Scenario

from .closed_loop import LoopPorts, closed_loop_toml
from .cpg_design import DesignError, RioDesign, design_rio

SETTLE_SHARE = 0.25  # the last quarter of a closed-loop run is its steady part


@dataclass(frozen=True)
class LoopRun:
    frequency_hz: float  # dominant frequency of the fed-back output
    speed: float | None  # |mean| of the speed output over whole periods, if one was named
    amplitude: float  # of the fed-back output (half its peak-to-peak)


def first_dip(f: np.ndarray, h: np.ndarray, noise: float = 1e-3) -> Feature:
    dips = [x for x in find_features(f, h, noise=noise) if x.kind == "dip"]
    if not dips:
        raise DesignError(f"the measured response has no anti-resonance dip in [{f[0]:.4g}, {f[-1]:.4g}] Hz")
    return dips[0]


def design_for(f: np.ndarray, h: np.ndarray, dip: Feature | float, peak_torque: float) -> RioDesign:
    """The RIO + W design on the measured (f, H), aimed at `dip` (Hz or a Feature)."""
    return design_rio(ResponseInterpolant(f, h), dip, peak_torque=peak_torque)


def run_loop(text: str, path: Path, ports: LoopPorts) -> LoopRun:
    """Co-simulate a closed-loop TOML and measure its steady oscillation."""
    from orchestrator.master import run

    scenario = parse_scenario(text, path)
    result = run(scenario)
    if result.stopped is not None:
        raise DesignError(f"the closed loop stopped: {result.stopped}")
    return _measured(scenario, result, ports)


def _measured(scenario: Scenario, result, ports: LoopPorts) -> LoopRun:
    window = SETTLE_SHARE * (scenario.experiment.stop - scenario.experiment.start)
    y = result[f"{ports.plant}.{ports.output}"]
    frequency = dominant_frequency(result.time, y, window)
    speed = None
    if ports.speed:
        speed = abs(mean_over_periods(result.time, result[f"{ports.plant}.{ports.speed}"], frequency, window))
    last = result.time >= result.time[-1] - window
    return LoopRun(frequency, speed, float(np.ptp(y[last]) / 2))


def write_loops(design: RioDesign, scenario: Scenario, ports: LoopPorts, out: Path, stop: float,
                source: str) -> dict[str, tuple[Path, str]]:
    """DIR/closed_loop.toml and DIR/unfiltered_loop.toml: {name: (path, text)}."""
    plant = scenario.components[ports.plant]
    step = scenario.experiment.step
    written = {}
    for name, filtered in (("closed_loop", True), ("unfiltered_loop", False)):
        text = closed_loop_toml(design, plant, ports, step, stop, filtered, source)
        written[name] = (atomic_write(out / f"{name}.toml", text), text)
    return written


def design_report(design: RioDesign, dip: Feature | None, loops: dict[str, LoopRun], ports: LoopPorts,
                  source: str) -> str:
    filtered, direct = loops["closed_loop"], loops["unfiltered_loop"]
    error = filtered.frequency_hz / design.target_hz - 1
    located = f" +- {dip.uncertainty:.2g} Hz" if dip is not None else ""
    lines = [f"# RIO + lag design for {ports.plant}.{ports.input} -> {ports.plant}.{ports.output}", "",
             f"Response: {source}.", "",
             "| quantity | value |", "| --- | --- |",
             f"| measured first anti-resonance | {design.target_hz:.6g} Hz{located} |",
             f"| predicted closed-loop frequency (harmonic balance, measured P) | {design.predicted_hz:.6g} Hz |",
             f"| achieved closed-loop frequency (closed_loop.toml) | {filtered.frequency_hz:.6g} Hz "
             f"({100 * error:+.2f} % from the anti-resonance) |",
             f"| same RIO without W (unfiltered_loop.toml) | {direct.frequency_hz:.6g} Hz |"]
    if filtered.speed is not None:
        lines += [f"| mean speed with W | {filtered.speed:.4g} |", f"| mean speed without W | {direct.speed:.4g} |"]
    lines += [f"| {ports.output} amplitude with / without W | {filtered.amplitude:.4g} / {direct.amplitude:.4g} |",
              "", "## Parameters", ""]
    lines += [f"- `{name}` = {getattr(design, name):.6g}: {why}" for name, why in design.explanation.items()]
    if design.other_crossings_hz:
        others = ", ".join(f"{f:.4g}" for f in design.other_crossings_hz)
        lines += ["", f"The phases balance also at {others} Hz: loops the RIO could settle on instead."]
    verdict = "entrains at" if abs(error) <= 0.05 else "does NOT entrain at"
    lines += ["", f"The designed loop {verdict} the anti-resonance (within 5 %).", ""]
    return "\n".join(lines)


def is_finite_positive(value: float) -> bool:
    return math.isfinite(value) and value > 0
