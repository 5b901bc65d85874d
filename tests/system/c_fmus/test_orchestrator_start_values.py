"""Start values of outputs and locals where FMI 2.0 allows them (initial="exact" or "approx"), on
the C Accumulator FMU whose state x is an output of initial="exact": the run starts from the
value set, as `fmpy.simulate_fmu` does; the other variables are refused naming the rule."""

from __future__ import annotations

import numpy as np
import pytest
from fmpy import simulate_fmu

from orchestrator.errors import ScenarioError
from orchestrator.master import run
from tests.fixtures.c_fmus.scenarios import scenario

START = {"x": 3.0, "n": 10, "u": 0.5}


def test_outputs_of_initial_exact_start_from_the_value_set_as_under_fmpy(c_fmus, tmp_path):
    fmu = c_fmus["Accumulator"]
    result = run(scenario(tmp_path, {"acc": (fmu, START)}, stop=2.0, step=0.25))
    reference = simulate_fmu(str(fmu), output_interval=0.25, start_values=START)
    assert result.columns == ["time", "acc.x", "acc.n", "acc.two"]
    for name in ("x", "n", "two"):
        assert np.array_equal(result[f"acc.{name}"], reference[name].astype(float)), name
    t = np.arange(9) * 0.25
    assert np.array_equal(result["acc.x"], 3.0 + 0.5 * t) and list(result["acc.n"]) == list(range(10, 19))


@pytest.mark.parametrize("name, message", [
    ("du", r'acc\.du is a local with initial="calculated"; FMI 2\.0 \(section 4\.2\.4\) allows a start value '
           r'only on an input or on a variable with initial="exact" or "approx"'),
    ("two", r'acc\.two is a constant \(variability="constant"\); FMI 2\.0 \(section 2\.2\.7\) forbids setting it'),
])
def test_calculated_and_constant_variables_are_refused_naming_the_rule(c_fmus, tmp_path, name, message):
    with pytest.raises(ScenarioError, match=rf"components\.acc\.parameters\.{name}: {message}$"):
        scenario(tmp_path, {"acc": (c_fmus["Accumulator"], {name: 1.0})})
