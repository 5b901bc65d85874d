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


def test_the_mean_of_the_input_polynomial_over_a_step_has_the_adams_weights():
    """Held-input FMUs get the step mean of the polynomial through the samples: through past
    samples only its weights are the Adams-Bashforth ones, through the new value as well the
    Adams-Moulton ones (closed forms)."""
    from orchestrator.master.extrapolation import mean_weights

    cases = {(0.0,): (1.0,), (-1.0, 0.0): (-1 / 2, 3 / 2), (-2.0, -1.0, 0.0): (5 / 12, -16 / 12, 23 / 12),
             (0.0, 1.0): (1 / 2, 1 / 2), (-1.0, 0.0, 1.0): (-1 / 12, 8 / 12, 5 / 12),
             (-2.0, -1.0, 0.0, 1.0): (1 / 24, -5 / 24, 19 / 24, 9 / 24)}
    for times, expected in cases.items():
        np.testing.assert_allclose(mean_weights(times), expected, rtol=1e-12, atol=1e-15)
    # unequal steps (step control): the weights still integrate every polynomial of their degree exactly
    # (two and three samples in closed form, four by divided differences)
    for times in ((-2.5, 0.0), (-0.4, 1.0), (-2.5, -0.75, 0.0), (-1.3, 0.0, 1.0), (-2.5, -0.75, 0.0, 1.0)):
        for degree in range(len(times)):
            exact = 1.0 / (degree + 1)  # mean of tau**degree over [0, 1]
            assert abs(sum(w * t**degree for w, t in zip(mean_weights(times), times)) - exact) < 1e-12
