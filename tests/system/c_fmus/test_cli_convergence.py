"""`orchestrator convergence`: the coupled linear FMUs of test_orchestrator_extrapolation at the
default steps; the observed orders it reports are those of the extrapolation (p + 1), and its
error estimates are within a few percent of the true errors (closed form expm(A t) x0)."""

from __future__ import annotations

import csv
import re

import numpy as np
import pytest
from scipy.linalg import expm

from orchestrator import cli
from tests.fixtures.c_fmus.scenarios import scenario_text

A = np.array([[-1.0, 1.0], [-1.0, -2.0]])
X0 = np.array([1.0, 0.0])


def study(c_fmus, tmp_path, order: int, *options: str) -> list[dict]:
    fmu = c_fmus["LinearSystem"]
    path = tmp_path / "coupled.toml"
    path.write_text(scenario_text({"p": (fmu, {"a": -1.0, "b": 1.0, "x_start": 1.0}),
                                   "q": (fmu, {"a": -2.0, "b": -1.0, "x_start": 0.0})},
                                  ("p.y -> q.u", "q.y -> p.u"), stop=2.0, step=0.01,
                                  settings={"algorithm": "jacobi", "extrapolation": order}))
    out = tmp_path / "out"
    assert cli.main(["convergence", str(path), "--out", str(out), *options]) == 0
    assert (out / "convergence.png").stat().st_size > 1000
    with open(out / "convergence.csv", newline="") as file:
        return list(csv.DictReader(file))


@pytest.mark.parametrize("order", [0, 1, 2])
def test_reports_the_order_of_the_extrapolation(c_fmus, tmp_path, order):
    rows = study(c_fmus, tmp_path, order, "--workers", "2" if order == 1 else "1")
    assert list(rows[0]) == ["signal", "step", "error_estimate", "observed_order"]
    assert [(r["signal"], float(r["step"])) for r in rows] == [
        (signal, h) for signal in ("p.y", "q.y") for h in (4e-3, 2e-3, 1e-3, 5e-4)]
    orders = [float(r["observed_order"]) for r in rows if r["observed_order"]]
    assert len(orders) == 6 and not [r for r in rows if float(r["step"]) == 5e-4 and r["observed_order"]]
    np.testing.assert_allclose(orders, order + 1, atol=0.25)


def test_error_estimates_are_close_to_the_true_errors(c_fmus, tmp_path):
    rows = study(c_fmus, tmp_path, 1, "--steps", "4e-3,2e-3,1e-3", "--signals", "p.y")
    assert [r["signal"] for r in rows] == ["p.y"] * 3
    from orchestrator.loading import load_scenario
    from orchestrator.master import run

    base = load_scenario(tmp_path / "coupled.toml")
    for row in rows:
        h = float(row["step"])
        result = run(base.with_experiment(step=h))
        grid = np.isclose(np.mod(result.time + 1e-12, 4e-3), 0, atol=1e-9)
        exact = np.array([(expm(A * t) @ X0)[0] for t in result.time[grid]])
        true = np.max(np.abs(result["p.y"][grid] - exact))
        assert float(row["error_estimate"]) == pytest.approx(true, rel=0.05)


@pytest.mark.parametrize(("steps", "message"), [
    ("4e-3,2e-3", "need at least three distinct positive steps"),
    ("4e-3,x", "expected numbers separated by commas"),
    ("4e-3,1.5e-3,1e-3", r"the coarsest step 0.004 s must be a whole multiple of the step \(0.0015 s\)"),
])
def test_steps_are_checked_in_one_line(c_fmus, tmp_path, capsys, steps, message):
    path = tmp_path / "s.toml"
    path.write_text(scenario_text({"p": (c_fmus["LinearSystem"], {"u": 0.0})}, stop=1.0, step=0.01))
    assert cli.main(["convergence", str(path), "--out", str(tmp_path / "out"), "--steps", steps]) == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1
    assert re.search(message, err)
