"""Algebraic loops of direct-feedthrough FMUs (the C Feedthrough FMU, y = k u + c) are solved at
initialization and at every step; the closed form of two gains in a loop is
y1 = c1 / (1 - k1 k2), y2 = k2 y1."""

from __future__ import annotations

import numpy as np
import pytest

from orchestrator.errors import ScenarioError
from orchestrator.master import run
from tests.fixtures.c_fmus.scenarios import scenario

LOOP = ("a.y -> b.u", "b.y -> a.u")


def gains(c_fmus, k1: float, c1: float, k2: float) -> dict:
    return {"a": (c_fmus["Feedthrough"], {"k": k1, "c": c1}), "b": (c_fmus["Feedthrough"], {"k": k2})}


@pytest.mark.parametrize("algorithm", ["gauss-seidel", "jacobi"])
def test_contracting_loop_gives_the_closed_form_at_every_step(c_fmus, tmp_path, algorithm):
    tolerance = 1e-12
    s = scenario(tmp_path, gains(c_fmus, 0.5, 1.0, -0.8), LOOP, stop=1.0, step=0.1,
                 settings={"algorithm": algorithm, "loop_tolerance": tolerance})
    result = run(s)
    assert result.stopped is None and len(result.time) == 11
    y1 = 1 / 1.4
    np.testing.assert_allclose(result["a.y"], y1, rtol=0, atol=2 * tolerance)
    np.testing.assert_allclose(result["b.y"], -0.8 * y1, rtol=0, atol=2 * tolerance)


def test_non_contracting_loop_is_solved_by_newton(c_fmus, tmp_path):
    s = scenario(tmp_path, gains(c_fmus, 2.0, 1.0, -0.8), LOOP, stop=0.5, step=0.1)  # gain product -1.6
    result = run(s)
    assert result.stopped is None
    np.testing.assert_allclose(result["a.y"], 1 / 2.6, rtol=0, atol=1e-9)
    np.testing.assert_allclose(result["b.y"], -0.8 / 2.6, rtol=0, atol=1e-9)


def test_a_loop_that_cannot_converge_stops_the_run_in_one_line(c_fmus, tmp_path):
    # k1 k2 = 1 with c1 = 1: y1 = y1 + 1 has no solution (the Jacobian of G - x is singular)
    s = scenario(tmp_path, gains(c_fmus, 1.0, 1.0, 1.0), LOOP, stop=0.5, step=0.1,
                 settings={"max_iterations": 7})
    with pytest.raises(Exception) as caught:
        run(s)
    message = str(caught.value)
    assert "\n" not in message
    assert message.startswith("algebraic loop a + b (a.y -> b.u, b.y -> a.u) did not converge at initialization")
    assert "iterations, residual" in message and "loop_tolerance 1e-10" in message


def test_loop_settings_are_checked(c_fmus, tmp_path):
    with pytest.raises(ScenarioError) as caught:
        scenario(tmp_path, gains(c_fmus, 0.5, 1.0, -0.8), LOOP,
                 settings={"loop_tolerance": 0.0, "max_iterations": 2.5, "extrapolation": 3})
    assert [p.split(": ", 1)[1] for p in caught.value.problems] == [
        "experiment.loop_tolerance: must be a number in (0, 1), got 0.0",
        "experiment.max_iterations: must be a whole number from 1 to 10000, got 2.5",
        "experiment.extrapolation: must be 0 (hold), 1 (linear) or 2 (quadratic), got 3"]


def test_a_loop_of_integers_is_refused(c_fmus, tmp_path):
    tp = {"a": (c_fmus["TypesPassThrough"], {}), "b": (c_fmus["TypesPassThrough"], {})}
    with pytest.raises(ScenarioError) as caught:
        scenario(tmp_path, tp, ("a.int_out -> b.int_in", "b.int_out -> a.int_in"))
    assert [p.split(": ", 1)[1] for p in caught.value.problems] == [
        "connections: a.int_out -> b.int_in closes a direct-feedthrough loop with an integer value: only Real "
        "loops can be iterated",
        "connections: b.int_out -> a.int_in closes a direct-feedthrough loop with an integer value: only Real "
        "loops can be iterated"]


def ramp(t: float, _h: float) -> float:
    return t


def test_a_loop_that_stops_converging_in_a_step_keeps_the_rows_before_it(c_fmus, tmp_path):
    # Units: work = torque * angle_in; Feedthrough: y = u + 1; work -> u, y -> angle_in, so
    # work = torque / (1 - torque), with torque = t driven: no solution in the step from t = 1 s
    components = {"w": (c_fmus["Units"], {}), "b": (c_fmus["Feedthrough"], {"k": 1.0, "c": 1.0})}
    s = scenario(tmp_path, components, ("w.work -> b.u", "b.y -> w.angle_in"), stop=2.0, step=0.1,
                 record=["w.work"])
    result = run(s, drives={"w.torque": ramp})
    stop = result.stopped
    assert stop is not None and stop.status == "not-converged" and stop.time == pytest.approx(1.0)
    assert str(stop).startswith("run stopped at t = 1 s: algebraic loop w + b (w.work -> b.u, b.y -> w.angle_in) "
                                "did not converge in the step from t = 1 s to 1.1 s: ")
    assert "iterations, residual" in str(stop) and "\n" not in str(stop)
    t = result.time
    np.testing.assert_allclose(t, np.arange(11) * 0.1, atol=1e-12)  # the rows up to the step that failed
    torque = np.maximum(t - 0.1, 0.0)  # each row is the end of a step driven with the torque at its start
    np.testing.assert_allclose(result["w.work"], torque / (1 - torque), rtol=1e-9, atol=1e-12)
