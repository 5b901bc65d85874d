"""Input extrapolation (experiment key `extrapolation`) on two coupled first-order linear FMUs
(the C LinearSystem FMU, x' = a x + b u, y = x, which declares canInterpolateInputs and takes the
input polynomial through fmi2SetRealInputDerivatives): x1' = -x1 + x2, x2' = -2 x2 - x1, whose
solution is expm(A t) x0. The coupling error of order-p extrapolation is O(h^(p+1))."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.linalg import expm

from orchestrator.master import run
from tests.fixtures.c_fmus.scenarios import scenario

A = np.array([[-1.0, 1.0], [-1.0, -2.0]])
X0 = np.array([1.0, 0.0])
STEPS = (0.04, 0.02, 0.01, 0.005)
STOP = 2.0


def coupled(c_fmus) -> dict:
    fmu = c_fmus["LinearSystem"]  # it gives dy/dt: linear extrapolation takes it (test_output_derivatives)
    return {"p": (fmu, {"a": -1.0, "b": 1.0, "x_start": 1.0}), "q": (fmu, {"a": -2.0, "b": -1.0, "x_start": 0.0})}


def largest_error(c_fmus, tmp_path, algorithm: str, order: int, h: float) -> float:
    s = scenario(tmp_path, coupled(c_fmus), ("p.y -> q.u", "q.y -> p.u"), stop=STOP, step=h,
                 settings={"algorithm": algorithm, "extrapolation": order})
    result = run(s)
    assert result.stopped is None
    exact = np.array([expm(A * t) @ X0 for t in result.time])
    return float(np.max(np.abs(np.column_stack([result["p.y"], result["q.y"]]) - exact)))


def observed_orders(c_fmus, tmp_path, algorithm: str, order: int) -> tuple[np.ndarray, np.ndarray]:
    errors = np.array([largest_error(c_fmus, tmp_path, algorithm, order, h) for h in STEPS])
    return errors, np.log2(errors[:-1] / errors[1:])


@pytest.mark.parametrize("order", [0, 1, 2])
def test_jacobi_and_gauss_seidel_converge_with_order_extrapolation_plus_one(c_fmus, tmp_path, order):
    jacobi_errors, jacobi = observed_orders(c_fmus, tmp_path, "jacobi", order)
    np.testing.assert_allclose(jacobi, order + 1, atol=0.25)
    seidel_errors, seidel = observed_orders(c_fmus, tmp_path, "gauss-seidel", order)
    assert np.all(seidel >= order + 1 - 0.25)
    if order != 1:  # at order 1, Jacobi's Taylor lines from the FMUs' own derivatives beat Gauss-Seidel's
        assert np.all(seidel_errors <= jacobi_errors)  # corrector through the new value


@pytest.mark.parametrize("algorithm", ["jacobi", "gauss-seidel"])
def test_an_fmu_that_holds_its_inputs_gets_the_mean_of_the_polynomial(c_fmus, tmp_path, algorithm):
    # Accumulator (x = 1 + integral of u) cannot interpolate inputs: the mean over the step
    # integrates the polynomial exactly, so the orders are those of the interpolating case.
    # x1' = -x1 + x2 (LinearSystem), x2' = x1 (Accumulator), x0 = (1, 1)
    a = np.array([[-1.0, 1.0], [1.0, 0.0]])
    components = {"p": (c_fmus["LinearSystem"], {"a": -1.0, "b": 1.0, "x_start": 1.0}),
                  "acc": (c_fmus["Accumulator"], {})}
    for order in (0, 1, 2):
        errors = []
        for h in STEPS:
            result = run(scenario(tmp_path, components, ("p.y -> acc.u", "acc.x -> p.u"), stop=STOP, step=h,
                                  record=["p.y", "acc.x"], settings={"algorithm": algorithm, "extrapolation": order}))
            exact = np.array([expm(a * t) @ np.array([1.0, 1.0]) for t in result.time])
            errors.append(np.max(np.abs(np.column_stack([result["p.y"], result["acc.x"]]) - exact)))
        np.testing.assert_allclose(np.log2(np.array(errors[:-1]) / errors[1:]), order + 1, atol=0.25)
