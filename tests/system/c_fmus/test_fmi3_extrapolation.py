"""Input extrapolation with what FMI 3.0 offers instead of input derivatives: intermediate update
(the FMU asks for its inputs inside fmi3DoStep) and fmi3GetOutputDerivatives. Each run is checked
against an independent recursion of the same coupled equations, to rounding.

- Counter (FMI 2.0: time_out = t) feeds Integrator3 (x' = u, ten substeps a step, an intermediate
  update at the end of each, u linear over a substep between the values set): with linear
  extrapolation the master sets u = t at every callback, so x = t^2/2 exactly after the first step
  (a hold from u(0) = 0: the counter gives no derivatives): x_k = t_k^2/2 - h^2/2. Held (order 0),
  u stays t_k over the step: x_k = h^2 k (k - 1) / 2.
- LinearSystem3 (x' = -x, x(0) = 1, giving dy/dt) feeds LinearSystem3 (x' = -x + u, which holds its
  input): the master writes the mean over the step of the FMU's Taylor line, y_a(t_k) (1 - h/2).
"""

from __future__ import annotations

import math

import numpy as np

from orchestrator.master import run
from tests.fixtures.c_fmus.scenarios import scenario

H = 0.1


def integrator_run(tmp_path, c_fmus, extrapolation: int):
    components = {"c": (c_fmus["Counter"], {"stop_at": 100.0}), "i": (c_fmus["Integrator3"], {})}
    return run(scenario(tmp_path, components, ["c.time_out -> i.u"], stop=1.0, step=H,
                        settings={"algorithm": "jacobi", "extrapolation": extrapolation}))


def test_intermediate_update_sets_the_extrapolated_input_inside_the_step(c_fmus, tmp_path):
    result = integrator_run(tmp_path, c_fmus, 1)
    assert result.steps is None or result.steps.get("rejected", 0) == 0
    k = np.arange(len(result.time))
    expected = np.where(k >= 1, (k * H) ** 2 / 2 - H * H / 2, 0.0)
    np.testing.assert_allclose(result["i.x"], expected, rtol=0, atol=1e-14)


def test_held_inputs_stay_held_through_the_intermediate_updates(c_fmus, tmp_path):
    result = integrator_run(tmp_path, c_fmus, 0)
    k = np.arange(len(result.time))
    np.testing.assert_allclose(result["i.x"], H * H * k * np.maximum(k - 1, 0) / 2, rtol=0, atol=1e-14)


def test_fmi3_output_derivatives_make_the_held_input_the_taylor_lines_mean(c_fmus, tmp_path):
    components = {"a": (c_fmus["LinearSystem3"], {"x_start": 1.0}), "b": (c_fmus["LinearSystem3"], {})}
    result = run(scenario(tmp_path, components, ["a.y -> b.u"], stop=2.0, step=H,
                          settings={"algorithm": "jacobi", "extrapolation": 1}))
    decay, x, expected = math.exp(-H), 0.0, [0.0]
    for k in range(len(result.time) - 1):  # y_a(t_k) = e^-t_k, its derivative -y_a(t_k)
        x = decay * x + (1 - decay) * math.exp(-k * H) * (1 - H / 2)
        expected.append(x)
    np.testing.assert_allclose(result["b.y"], expected, rtol=0, atol=1e-14)
    np.testing.assert_allclose(result["a.y"], np.exp(-result.time), rtol=1e-14)
