"""Step-size control (experiment key `tolerance`) on the coupled linear FMUs of
test_orchestrator_extrapolation (closed form expm(A t) x0, signals of peak 1): the true largest
error follows the tolerance, rejected steps are rolled back, rows land on the record grid, and
FMUs that cannot roll back or vary their step are refused by name."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.linalg import expm

from orchestrator.errors import ScenarioError
from orchestrator.master import run
from tests.fixtures.c_fmus.scenarios import scenario

A = np.array([[-1.0, 1.0], [-1.0, -2.0]])
X0 = np.array([1.0, 0.0])
LINKS = ("p.y -> q.u", "q.y -> p.u")


def coupled(c_fmus, name: str = "LinearSystem") -> dict:
    return {"p": (c_fmus[name], {"a": -1.0, "b": 1.0, "x_start": 1.0}),
            "q": (c_fmus[name], {"a": -2.0, "b": -1.0, "x_start": 0.0})}


def true_errors(result) -> dict[str, float]:
    exact = np.array([expm(A * t) @ X0 for t in result.time])
    return {name: float(np.max(np.abs(result[name] - exact[:, k]))) for k, name in enumerate(("p.y", "q.y"))}


def true_error(result) -> float:
    return max(true_errors(result).values())


@pytest.mark.parametrize("algorithm", ["jacobi", "gauss-seidel"])
@pytest.mark.parametrize("order", [0, 1, 2])
def test_the_error_estimate_brackets_the_true_error(c_fmus, tmp_path, algorithm, order):
    """The tolerance bounds the local error of a step: the true (global) error falls with it,
    and the reported error_estimate is within [true / 3, 10 true] of it."""
    found = []
    for tolerance in (1e-3, 1e-4, 1e-5):
        result = run(scenario(tmp_path, coupled(c_fmus), LINKS, stop=4.0, step=0.01, interval=0.1,
                              settings={"algorithm": algorithm, "extrapolation": order, "tolerance": tolerance}))
        assert result.stopped is None
        np.testing.assert_array_equal(result.time, np.arange(41) * 0.1)  # the grid t0 + k * interval
        for name, true in true_errors(result).items():
            assert result.error_estimate[name] / 10 <= true <= 3 * result.error_estimate[name]
        assert result.steps["largest"] <= 0.1 + 1e-12
        found.append(true_error(result))
    assert found[0] >= found[1] >= found[2]  # equal where max_step (the record interval) binds


def test_a_first_step_too_long_is_rolled_back_and_retried_shorter(c_fmus, tmp_path):
    result = run(scenario(tmp_path, coupled(c_fmus), LINKS, stop=4.0, step=0.1, interval=0.1,
                          settings={"tolerance": 1e-5}))
    steps = result.steps
    assert steps["rejected"] > 0 and steps["smallest"] < 0.01 < steps["largest"] <= 0.1 + 1e-12
    for name, true in true_errors(result).items():
        assert result.error_estimate[name] / 10 <= true <= 3 * result.error_estimate[name]


def test_a_stop_off_the_record_grid_gets_its_own_last_row(c_fmus, tmp_path):
    result = run(scenario(tmp_path, coupled(c_fmus), LINKS, stop=1.05, step=0.01, interval=0.1,
                          settings={"extrapolation": 1, "tolerance": 1e-4}))
    np.testing.assert_allclose(result.time, [*np.arange(11) * 0.1, 1.05], rtol=0, atol=1e-15)
    for name, true in true_errors(result).items():
        assert result.error_estimate[name] / 10 <= true <= 3 * result.error_estimate[name]


def test_fmus_that_cannot_roll_back_or_vary_the_step_are_named(c_fmus, tmp_path):
    with pytest.raises(ScenarioError) as caught:
        scenario(tmp_path, {**coupled(c_fmus, "LinearSystemNoState"), "ball": (c_fmus["BouncingBall"], {})}, LINKS,
                 settings={"tolerance": 1e-4})
    assert [p.split(": ", 1)[1] for p in caught.value.problems] == [
        "experiment.tolerance: step-size control rolls steps back and retries them shorter, and p, q cannot get "
        "and set its FMU state (canGetAndSetFMUstate)",
        "experiment.tolerance: step-size control rolls steps back and retries them shorter, and ball cannot take "
        "variable steps (canHandleVariableCommunicationStepSize)"]


@pytest.mark.parametrize(("settings", "problem"), [
    ({"min_step": 1e-4}, "experiment.min_step: needs a tolerance (without one the step is fixed)"),
    ({"tolerance": 2.0}, "experiment.tolerance: must be a number in (0, 1), got 2.0"),
    ({"tolerance": 1e-4, "max_step": 1e-3}, "experiment.step: step = 0.01 s must lie between min_step and max_step"),
])
def test_control_settings_are_checked(c_fmus, tmp_path, settings, problem):
    with pytest.raises(ScenarioError) as caught:
        scenario(tmp_path, coupled(c_fmus), LINKS, stop=1.0, step=0.01, settings=settings)
    assert [p.split(": ", 1)[1] for p in caught.value.problems] == [problem]


@pytest.mark.parametrize("order", [1, 2])
def test_extrapolated_inputs_of_an_fmu_that_holds_them_are_rolled_back_with_the_step(c_fmus, tmp_path, order):
    """Accumulator (x = 1 + integral of u) holds its input: it gets the step mean of the input
    polynomial from the history's samples, which a rejected or doubled step must restore with
    the FMU states (the halves once read stale samples, and with extrapolation 2 the estimate left
    [true / 3, 10 true]). x1' = -x1 + x2 (LinearSystem), x2' = x1, x0 = (1, 1)."""
    a = np.array([[-1.0, 1.0], [1.0, 0.0]])
    components = {"p": (c_fmus["LinearSystem"], {"a": -1.0, "b": 1.0, "x_start": 1.0}),
                  "acc": (c_fmus["Accumulator"], {})}
    for tolerance in (1e-4, 1e-6):
        result = run(scenario(tmp_path, components, ("p.y -> acc.u", "acc.x -> p.u"), stop=2.0, step=0.01,
                              interval=0.1, record=["p.y", "acc.x"],
                              settings={"extrapolation": order, "tolerance": tolerance}))
        exact = np.array([expm(a * t) @ np.array([1.0, 1.0]) for t in result.time])
        for k, name in enumerate(("p.y", "acc.x")):
            true = float(np.max(np.abs(result[name] - exact[:, k])))
            assert result.error_estimate[name] / 10 <= true <= 3 * result.error_estimate[name], (tolerance, name)
