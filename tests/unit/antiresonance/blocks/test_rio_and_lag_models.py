"""The RIO realisation and the lag filter against closed forms and an independent ODE solve."""

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.linalg import expm

from antiresonance.blocks.lag_filter import lag_advance, lag_problems
from antiresonance.blocks.rio_dynamics import RioParameters, rio_advance, rio_output, rio_rhs


def test_realisation_has_transfer_f_of_s():
    # with mu = 0 each component is q = f(s) w, f(s) = 2 w_o s/(s + w_o)^2; a step of y makes
    # w1 = h y, so q1(t) = q1 impulse part + 2 w_o h y t exp(-w_o t) (inverse Laplace of 2 w_o/(s+w_o)^2)
    p = RioParameters(f_o=1.5, mu=0.0, h=3.0, q1_start=0.0, q2_start=0.0)
    w_o, y = p.omega_o, 0.2
    state, t, dt = p.initial_state(), 0.0, 1e-3
    for k in range(1, 2001):
        state = rio_advance(state, y, dt, p)
        t = k * dt
        expected = 2 * w_o * p.h * y * t * math.exp(-w_o * t)
        assert state[1] == pytest.approx(expected, abs=1e-9)
        assert state[3] == pytest.approx(-expected, abs=1e-9)


def test_small_antisymmetric_oscillation_grows_as_the_linearised_coupling_predicts():
    # q1 = -q2 = q small: w1 = -mu tanh(q2) ~ mu q, so (p, q)' = w_o [[0, 1], [-1, 2 (mu - 1)]] (p, q):
    # for mu = 1.2 a growing oscillation at w_o sqrt(1 - 0.04), the linear reading of M = -mu [[0,1],[1,0]]
    p = RioParameters(f_o=1.0, mu=1.2, h=0.0, q1_start=1e-7, q2_start=-1e-7)
    w_o = p.omega_o
    linear = w_o * np.array([[0.0, 1.0], [-1.0, 2 * (p.mu - 1)]])
    state = p.initial_state()
    for k in range(1, 1501):
        state = rio_advance(state, 0.0, 1e-3, p)
        expected = expm(linear * k * 1e-3) @ np.array([0.0, 1e-7])
        assert state[1] == pytest.approx(expected[1], rel=1e-6, abs=1e-15)
        assert state[3] == pytest.approx(-expected[1], rel=1e-6, abs=1e-15)


def test_free_rio_matches_its_ode_solved_by_scipy():
    p = RioParameters(f_o=2.0, h=0.0)
    sol = solve_ivp(lambda t, x: rio_rhs(x, 0.0, p), (0, 5), p.initial_state(), rtol=1e-11, atol=1e-13,
                    dense_output=True)
    state = p.initial_state()
    for k in range(1, 501):
        state = rio_advance(state, 0.0, 0.01, p)  # 10 ms communication steps: substeps inside
        # five substeps of 2 ms (w_o dt = 0.025): RK4's global error reaches ~1.1e-7 after 5 s
        np.testing.assert_allclose(state, sol.sol(k * 0.01), atol=3e-7)
    # it oscillates on its own: the torque keeps changing sign with a bounded amplitude
    u = [rio_output(sol.sol(t), p) for t in np.linspace(2.5, 5, 500)]
    assert max(u) > 0.5 * p.g and min(u) < -0.5 * p.g and max(abs(v) for v in u) <= 2 * p.g


def test_rio_parameter_problems_name_the_parameter():
    assert any("f_o" in m for m in RioParameters(f_o=0.0).problems())
    assert any(m.startswith("h must be finite") for m in RioParameters(h=float("inf")).problems())
    assert RioParameters().problems() == []


@pytest.mark.parametrize("h", [1e-4, 1e-3, 0.05, 0.2])
def test_lag_step_response_is_exact_at_any_step(h):
    k, T = math.sqrt(2), 1 / (7 * math.pi)
    y = 0.0
    for i in range(1, int(round(1.0 / h)) + 1):
        y = lag_advance(y, 1.0, k, T, h)
        assert y == pytest.approx(k * (1 - math.exp(-i * h / T)), rel=1e-12, abs=1e-15)


def test_lag_problems():
    assert lag_problems(1.0, 0.0, 0.0) == ["T must be > 0 s, got 0.0"]
    assert "k must be finite" in lag_problems(float("nan"), 1.0, 0.0)[0]
