"""antiresonance.paper.harmonic_balance: the phase balance of section 4.

Expected values: R(jw)^-1 from the paper's definition of R and f(s) at a vanishing describing
function gain, W(s) = a/(1 + tau s) at its corner, analytic phase differences with known zeros,
and the self-consistent phase balance solved by bracketing in the test."""

import math

import numpy as np
import pytest
from scipy.optimize import brentq

from antiresonance.blocks.chain_dynamics import LinkChain
from antiresonance.paper.harmonic_balance import lag_response, phase_crossings, predicted_frequency, rio_inverse_phase

HZ = 2 * np.pi
G, MU = 1e-5, 1.2  # section 4
LAG = (math.sqrt(2), 1 / (7 * math.pi))


@pytest.fixture(scope="module")
def chain():
    return LinkChain()


def r_inverse(f: np.ndarray, f_o: float, gh_sign: float, kappa: float = 1e-9) -> np.ndarray:
    """R(jw)^-1 with R = 2 g h kappa f(s) / (1 - mu kappa f(s)), f(s) = 2 w_o s/(s + w_o)^2."""
    s, w_o = 1j * HZ * f, HZ * f_o
    fs = 2 * w_o * s / (s + w_o) ** 2
    return (1 - MU * kappa * fs) / (2 * G * gh_sign * 1e3 * kappa * fs)


def wrapped(x):
    return np.angle(np.exp(1j * np.asarray(x)))


def test_rio_inverse_phase_at_the_rio_frequency_and_in_the_limits():
    f_o = 12.0
    assert rio_inverse_phase(np.array([f_o]), f_o, +1)[0] == pytest.approx(0.0, abs=1e-15)
    assert rio_inverse_phase(np.array([f_o]), f_o, -1)[0] == pytest.approx(-math.pi, abs=1e-15)
    ends = np.array([1e-5 * f_o, 1e5 * f_o])  # varpi -> -inf, +inf
    np.testing.assert_allclose(rio_inverse_phase(ends, f_o, +1), [-math.pi / 2, math.pi / 2], atol=1e-4)
    np.testing.assert_allclose(rio_inverse_phase(ends, f_o, -1), [-3 * math.pi / 2, -math.pi / 2], atol=1e-4)
    # w = 2 w_o: varpi = (2 - 1/2)/2 = 3/4
    assert rio_inverse_phase(np.array([2 * f_o]), f_o, +1)[0] == pytest.approx(math.atan(0.75), abs=1e-14)


def test_rio_inverse_phase_is_the_phase_of_R_inverse_at_small_kappa():
    f = np.linspace(0.2, 20.0, 200)
    for f_o, sign in ((12.0, +1), (0.1, -1), (3.0, +1), (3.0, -1)):
        diff = wrapped(rio_inverse_phase(f, f_o, sign) - np.angle(r_inverse(f, f_o, sign)))
        np.testing.assert_allclose(diff, 0.0, atol=1e-6)


def test_lag_response_at_the_corner_and_the_ends():
    k, T = 2.0, 0.1
    corner = 1 / (HZ * T)
    w = lag_response(np.array([0.0, corner, 1e6 * corner]), k, T)
    assert w[0] == k
    assert abs(w[1]) == pytest.approx(k / math.sqrt(2), rel=1e-14)
    assert np.degrees(np.angle(w[1])) == pytest.approx(-45.0, abs=1e-12)
    assert np.degrees(np.angle(w[2])) == pytest.approx(-90.0, abs=1e-4)


def test_papers_lag_filter_keeps_the_gain_and_takes_45_deg_at_3_5_hz():
    w = lag_response(np.array([3.5]), *LAG)[0]  # 1/tau = 7 pi rad/s = 3.5 Hz
    assert abs(w) == pytest.approx(1.0, rel=1e-14)
    assert np.degrees(np.angle(w)) == pytest.approx(-45.0, abs=1e-12)


def test_phase_crossings_of_a_linear_phase_difference_and_not_its_wraps():
    f = np.linspace(0.0, 3.0, 301)
    target = 0.7 * np.sin(f)  # any target phase
    loop = (1e-6 + f) * np.exp(1j * (target + 4.0 * (f - 1.23)))  # difference 4 (f - 1.23): zero at 1.23 + k pi/2
    np.testing.assert_allclose(phase_crossings(f, loop, target), [1.23, 1.23 + math.pi / 2], atol=1e-12)
    falling = np.exp(1j * (target - 4.0 * (f - 1.23)))  # the other direction, same zeros
    np.testing.assert_allclose(phase_crossings(f, falling, target), [1.23, 1.23 + math.pi / 2], atol=1e-12)


def test_phase_crossings_of_a_curved_phase_difference():
    f = np.linspace(0.2, 10.0, 4901)
    loop = np.exp(1j * np.arctan(3 * (f - 4.4321)))  # zero at 4.4321 only, at most 90 deg from it
    np.testing.assert_allclose(phase_crossings(f, loop, np.zeros_like(f)), [4.4321], atol=1e-9)
    assert phase_crossings(f, np.exp(1j * (0.1 + 0 * f)), np.zeros_like(f)).size == 0


def test_phase_crossings_counts_a_zero_on_a_grid_point_once():
    f = np.arange(11.0)
    for d in (0.3 * (f - 4.0), -0.3 * (f - 4.0)):
        np.testing.assert_allclose(phase_crossings(f, np.exp(1j * d), np.zeros_like(f)), [4.0], atol=1e-12)


def balance_error(chain: LinkChain, f_hz: float, f_o: float, gh_sign: float, lag) -> float:
    """Wrapped angle(W P) - angle(R^-1) at f, with P linearised at the averaged swim speed at f
    for the first harmonic 4/pi * 2 g of the saturated RIO torque."""
    a = 4 / math.pi * 2 * G
    vx = brentq(lambda v: chain.mean_acceleration(HZ * f_hz, v, a), -0.5, 0.0, xtol=1e-15)
    w = 1.0 if lag is None else lag[0] / (1 + 1j * HZ * f_hz * lag[1])
    loop = chain.transfer(HZ * f_hz, vx)[0] * w
    return float(np.angle(loop / r_inverse(np.array([f_hz]), f_o, gh_sign)[0]))


@pytest.mark.parametrize("f_o, gh_sign, lag, bracket, paper", [
    (12.0, +1, None, (3.5, 4.5), (3.5, 4.5)),  # positive feedback: about 4 Hz
    (0.1, -1, None, (5.0, 6.0), (5.5, 6.0)),  # negative feedback: a little below 6 Hz
    (0.1, -1, LAG, (2.6, 3.6), (2.6, 3.5)),  # negative feedback + W: near the anti-resonance
])
def test_predicted_frequency_is_the_self_consistent_phase_balance(chain, f_o, gh_sign, lag, bracket, paper):
    expected = brentq(lambda f: balance_error(chain, f, f_o, gh_sign, lag), *bracket, xtol=1e-12)
    predicted = predicted_frequency(chain, f_o, gh_sign, lag)
    assert predicted == pytest.approx(expected, abs=1e-4)
    assert paper[0] <= predicted <= paper[1]


def test_predicted_frequency_is_nan_without_a_crossing(chain):
    # below 1 Hz angle P is near 0 while angle R^-1 is near -90 deg for w_o = 12 Hz
    assert math.isnan(predicted_frequency(chain, 12.0, +1, f=np.linspace(0.2, 1.0, 101)))
