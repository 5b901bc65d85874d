"""The input polynomial: Taylor coefficients at 0 of the interpolant through samples reproduce a
polynomial of that degree exactly, whatever the sample times."""

from __future__ import annotations

import numpy as np

from orchestrator.master.extrapolation import taylor_coefficients


def test_samples_of_a_quadratic_give_its_coefficients():
    times = np.array([-0.02, -0.01, 0.0, 0.01])[:3]
    values = np.column_stack([3.0 - 2.0 * times + 5.0 * times**2, 1.0 + 0 * times])
    np.testing.assert_allclose(taylor_coefficients(times, values), [[3.0, 1.0], [-2.0, 0.0], [5.0, 0.0]],
                               rtol=1e-9, atol=1e-12)
    uneven = np.array([0.3, -0.1, 0.05])  # any order, any spacing
    np.testing.assert_allclose(taylor_coefficients(uneven, (7 - uneven + uneven**2)[:, None])[:, 0], [7, -1, 1],
                               rtol=1e-12)


def test_one_sample_is_a_hold_and_two_a_line():
    np.testing.assert_array_equal(taylor_coefficients(np.array([0.0]), np.array([[4.0]])), [[4.0]])
    np.testing.assert_allclose(taylor_coefficients(np.array([-0.5, 0.0]), np.array([[1.0], [2.0]])), [[2.0], [2.0]])
