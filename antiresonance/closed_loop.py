"""The closed loop a design-cpg run writes and co-simulates: plant + Rio + FirstOrder, every value
explained in a TOML comment (and the same RIO without the filter, for comparison)."""

from __future__ import annotations

import json
import math
from dataclasses import dataclass

from orchestrator.model.scenario import Component

from .cpg_design import RioDesign

RIO_FMU, LAG_FMU = "@antiresonance/Rio.fmu", "@antiresonance/FirstOrder.fmu"


@dataclass(frozen=True)
class LoopPorts:
    plant: str  # the plant's instance name
    input: str  # its torque input
    output: str  # the fed-back output (phi1)
    speed: str | None = None  # an output whose mean is the achieved speed, if any


def _toml_value(value) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return repr(value) if math.isfinite(value) else ("nan" if math.isnan(value) else
                                                         ("inf" if value > 0 else "-inf"))
    if isinstance(value, int):
        return str(value)
    return json.dumps(str(value))


def _inline(values: dict) -> str:
    return "{ " + ", ".join(f"{k} = {_toml_value(v)}" for k, v in values.items()) + " }"


def closed_loop_toml(design: RioDesign, plant: Component, ports: LoopPorts, step: float, stop: float,
                     filtered: bool = True, source: str = "", antiresonance_hz: float | None = None) -> str:
    """Scenario TOML of the designed loop (filtered) or of the same RIO fed straight by the output."""
    p, rio_in = ports.plant, "lag.u" if filtered else "rio.u"
    dip = design.target_hz if antiresonance_hz is None else antiresonance_hz
    lines = [f"# Written by `orchestrator design-cpg`{f' from {source}' if source else ''}.",
             f"# For the measured first anti-resonance {dip:.6g} Hz of {p}.{ports.input} -> {p}.{ports.output}:",
             f"# section 4's harmonic balance on the measured response balances at {design.predicted_hz:.6g} Hz"
             + ("" if abs(design.target_hz - dip) < 1e-9 * dip else
                " (aimed off the anti-resonance so that the co-simulated loop lands on it)") + ".",
             f'description = "{"RIO + lag" if filtered else "RIO without the lag"} on {p}, designed for '
             f'{design.target_hz:.4g} Hz"',
             "connections = [",
             f'    "rio.y -> {p}.{ports.input}",  # the RIO torque drives the plant',
             f'    "{p}.{ports.output} -> {rio_in}",  # the measured output{" through W" if filtered else ""} '
             "is the RIO's sensory signal",
             *(['    "lag.y -> rio.u",'] if filtered else []),
             "]", "",
             f"[components.{p}]", f'fmu = {json.dumps(plant.fmu.as_posix())}  # the plant of the measurement']
    if plant.parameters:
        lines.append(f"parameters = {_inline(dict(plant.parameters))}  # as in the measured scenario")
    lines += ["", "[components.rio]", f'fmu = "{RIO_FMU}"']
    lines += [f"# {name} = {getattr(design, name):.6g}: {design.explanation[name]}" for name in ("f_o", "mu", "g", "h")]
    lines.append(f"parameters = {_inline(design.rio_parameters)}")
    if filtered:
        lines += ["", "[components.lag]", f'fmu = "{LAG_FMU}"  # W(s) = k/(1 + T s)']
        lines += [f"# {name} = {getattr(design, name):.6g}: {design.explanation[name]}" for name in ("T", "k")]
        lines.append(f"parameters = {_inline(design.filter_parameters)}")
    recorded = [f"{p}.{ports.output}", "rio.y"] + (["lag.y"] if filtered else [])
    recorded += [f"{p}.{ports.speed}"] if ports.speed else []
    lines += ["", "[experiment]", "start = 0.0", f"stop = {stop!r}", f"step = {step!r}  # as in the measured scenario",
              "", "[record]", f"variables = {json.dumps(recorded)}", ""]
    return "\n".join(lines)
