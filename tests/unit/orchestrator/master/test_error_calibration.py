"""The error_estimate of a run under step-size control is calibrated (issue 12): on the paper's
fig2 and rio_negative_lag scenarios, cut short to keep the test cheap (fig2 to 1.5 s, the RIO
loop to 2 s), at tolerance 1e-4, the true largest error of plant.vx and plant.phi1 against a fixed-step
run at h = 5e-5 s is at most 3x the estimate, and the estimate at most 10x the true error.
benchmarks/error_calibration.py has the whole runs at three tolerances."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest

from orchestrator.loading import load_scenario
from orchestrator.master import run

SCENARIOS = Path(__file__).resolve().parents[4] / "scenarios"
SIGNALS = ("plant.vx", "plant.phi1")


def cut(name: str, stop: float, **experiment):
    scenario = load_scenario(SCENARIOS / f"{name}.toml", experiment={"stop": stop, **experiment})
    return dataclasses.replace(scenario, record=SIGNALS, record_interval=0.01)


@pytest.mark.slow
@pytest.mark.parametrize(("name", "stop", "algorithm"), [("fig2_sine_2hz", 1.5, "gauss-seidel"),
                                                         ("fig2_sine_2hz", 1.5, "jacobi"),
                                                         ("rio_negative_lag", 2.0, "gauss-seidel")])
def test_the_error_estimate_brackets_the_true_error(built_fmus, name, stop, algorithm):
    reference = run(cut(name, stop, step=5e-5, algorithm=algorithm))
    result = run(cut(name, stop, tolerance=1e-4, algorithm=algorithm))
    assert result.stopped is None and result.steps["accepted"] > 0
    np.testing.assert_allclose(result.time, reference.time, rtol=0, atol=1e-12)  # both on the 0.01 s grid
    for signal in SIGNALS:
        true = float(np.abs(result[signal] - reference[signal]).max())
        estimate = result.error_estimate[signal]
        assert true > 0 and estimate / 10 <= true <= 3 * estimate, (signal, true, estimate)
