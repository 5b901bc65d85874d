"""Shared by error_calibration.py and step_control_efficiency.py: the paper's scenarios cut to a
stop time, recorded every 0.01 s (plant.vx, plant.phi1), their fixed-step reference runs at
h = 5e-5 s (and 1e-4 s, whose difference is the reference's own first-order error), cached in
build/benchmarks/ by scenario (its file's digest), stop and step, and the true largest error of a run against them."""

from __future__ import annotations

import dataclasses
import hashlib
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from orchestrator.loading import load_scenario  # noqa: E402
from orchestrator.master import run  # noqa: E402

SCENARIOS = {"fig2": ("fig2_sine_2hz", 10.0), "rio_negative_lag": ("rio_negative_lag", 40.0)}
SIGNALS = ("plant.vx", "plant.phi1")
INTERVAL = 0.01
CACHE = ROOT / "build" / "benchmarks"


def scenario(name: str, stop: float, **experiment):
    file, _ = SCENARIOS[name]
    loaded = load_scenario(ROOT / "scenarios" / f"{file}.toml", experiment={"stop": stop, **experiment})
    return dataclasses.replace(loaded, record=SIGNALS, record_interval=INTERVAL)


def timed(scenario_):
    """(result, wall seconds, CPU seconds of this process)."""
    wall, cpu = time.perf_counter(), time.process_time()
    result = run(scenario_)
    return result, time.perf_counter() - wall, time.process_time() - cpu


def fixed(name: str, stop: float, step: float) -> dict[str, np.ndarray]:
    """The columns of a fixed-step run (cached)."""
    file, _ = SCENARIOS[name]
    digest = hashlib.sha256((ROOT / "scenarios" / f"{file}.toml").read_bytes()).hexdigest()[:12]
    path = CACHE / f"{name}_{digest}_{stop:g}_{step:g}.npz"  # an edited scenario is a new reference
    if path.is_file():
        return dict(np.load(path))
    result, wall, _ = timed(scenario(name, stop, step=step))
    print(f"  (fixed-step run of {name} to {stop:g} s at h = {step:g} s: {wall:.0f} s)", flush=True)
    columns = {"time": result.time, **{s: result[s] for s in SIGNALS}}
    CACHE.mkdir(parents=True, exist_ok=True)
    np.savez(path, **columns)
    return columns


def true_errors(result, reference: dict[str, np.ndarray]) -> dict[str, float]:
    assert np.allclose(result.time, reference["time"], rtol=0, atol=1e-9), "rows off the reference's grid"
    return {s: float(np.abs(result[s] - reference[s]).max()) for s in SIGNALS}


def reference_error(name: str, stop: float) -> dict[str, float]:
    """max |y(1e-4) - y(5e-5)|: the 5e-5 reference's own error if the coupling is first order."""
    fine, coarse = fixed(name, stop, 5e-5), fixed(name, stop, 1e-4)
    return {s: float(np.abs(fine[s] - coarse[s]).max()) for s in SIGNALS}
