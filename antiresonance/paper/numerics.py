"""How the paper suite steps its co-simulations, and the report's account of it.

By default each scenario and sweep file says (fixed steps: the sine-driven sweeps at 1 ms with
held inputs, the negative-feedback RIO loops at 2 ms with linear extrapolation, see the files). With a tolerance
(`orchestrator reproduce --tolerance TOL`) every co-simulation runs under step-size control at it,
the file's step being the first one, and records a row every CONTROLLED_ROWS so that the
controller may lengthen its steps up to there (steps land on the rows).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from pathlib import Path

from orchestrator.loading import load_scenario, load_sweep
from orchestrator.model.scenario import Scenario
from orchestrator.sweep.spec import Sweep

# s: the metrics' windows (5-10 s) then hold 12 or more rows per period of the fastest swept
# signal (8 Hz), and a step may grow to 10 ms where the error allows
CONTROLLED_ROWS = 0.01
INPUTS = ("held inputs", "linear input extrapolation", "quadratic input extrapolation")


@dataclass(frozen=True)
class Numerics:
    tolerance: float | None = None  # None: each file's own numerics

    def scenario(self, path: Path) -> Scenario:
        return self._rows(load_scenario(path, experiment=self._experiment()))

    def sweep(self, path: Path) -> Sweep:
        sweep = load_sweep(path, experiment=self._experiment())
        return dataclasses.replace(sweep, scenario=self._rows(sweep.scenario))

    def _experiment(self) -> dict:
        return {} if self.tolerance is None else {"tolerance": self.tolerance}

    def _rows(self, scenario: Scenario) -> Scenario:
        if self.tolerance is None:
            return scenario
        return dataclasses.replace(scenario, record_interval=max(CONTROLLED_ROWS, scenario.record_interval or 0.0))


def described(label: str, scenario: Scenario) -> str:
    """One line of the report's Numerics section: how `label`'s co-simulations were stepped."""
    exp = scenario.experiment
    inputs = INPUTS[int(exp.extrapolation or 0)]
    if exp.tolerance is None:
        steps = f"fixed steps of {exp.step * 1e3:g} ms"
    else:
        rows = scenario.record_interval or exp.step
        steps = (f"step-size control at tolerance {exp.tolerance:g} (first step {exp.step * 1e3:g} ms, "
                 f"rows every {rows * 1e3:g} ms)")
    return f"- {label}: {steps}, {inputs}, {exp.algorithm}"
