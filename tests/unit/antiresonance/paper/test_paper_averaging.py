"""antiresonance.paper.averaging: Figs. 4-6 from eq. (3).

Expected values: eq. (3) written out in the test from the paper's formulas, its zero by brentq
(not by the fixed-point iteration), the undamped modes from a generalized eigenproblem, and the
paper's numbers where it states them."""

import numpy as np
import pytest
from scipy.linalg import eigh
from scipy.optimize import brentq, minimize_scalar

from antiresonance.blocks.chain_dynamics import ChainParameters, LinkChain, mass_perturbation
from antiresonance.paper.averaging import (
    DRIVE_AMPLITUDE,
    acceleration_curves,
    mass_study,
    peak_speed_frequency,
    speed_response,
)

HZ = 2 * np.pi
A = 30e-6  # N*m, section 3


@pytest.fixture(scope="module")
def chain():
    return LinkChain()


def theta_hat(chain: LinkChain, omega: float, vx: float, a: float = A) -> np.ndarray:
    """(K - J w^2 + j w D)^-1 B a with the general K = v_x Lambda + C^T K C."""
    K = vx * chain.Lambda + chain.spring
    return np.linalg.solve(K - chain.J * omega**2 + 1j * omega * chain.D, np.array([1.0, -1.0, 0.0]) * a)


def alpha_eq3(chain: LinkChain, omega: float, vx: float, a: float = A) -> float:
    """alpha_x = (th* Q th - (2 sum c_t + th* C_o th) v_x) / (2 m), Q = j w (Lambda - Lambda^T)/2."""
    th = theta_hat(chain, omega, vx, a)
    Q = 1j * omega * (chain.Lambda - chain.Lambda.T) / 2
    drag = 2 * chain.c_t.sum() + np.sum(chain.c_o * np.abs(th) ** 2)
    return float(((th.conj() @ Q @ th).real - drag * vx) / (2 * chain.m))


def swim_speed(chain: LinkChain, f_hz: float, a: float = A) -> float:
    """The zero of alpha_x(v_x), by bracketing."""
    return brentq(lambda v: alpha_eq3(chain, HZ * f_hz, v, a), -0.5, 0.0, xtol=1e-15, rtol=1e-14)


def best_frequency(chain: LinkChain, lo: float, hi: float) -> tuple[float, float]:
    best = minimize_scalar(lambda f: swim_speed(chain, f), bounds=(lo, hi), method="bounded", options={"xatol": 1e-7})
    return float(best.x), float(-best.fun)


def test_drive_amplitude_is_the_papers_30_micro_newton_metre():
    assert DRIVE_AMPLITUDE == 30e-6


def test_acceleration_curves_tabulate_eq3(chain):
    f, vx = np.array([1.0, 2.0, 4.0]), np.linspace(-0.15, 0.02, 7)
    curves = acceleration_curves(chain, f, vx)
    assert curves.alpha.shape == (3, 7)
    expected = [[alpha_eq3(chain, HZ * fi, v) for v in vx] for fi in f]
    np.testing.assert_allclose(curves.alpha, expected, rtol=1e-9, atol=1e-15)
    np.testing.assert_array_equal(curves.f, f)
    np.testing.assert_array_equal(curves.vx, vx)


def test_acceleration_curves_fall_through_zero_at_the_swim_speed_with_negative_slope(chain):
    f = np.array([1.0, 2.0, 3.0, 5.0])
    curves = acceleration_curves(chain, f, np.linspace(-0.15, 0.02, 5))
    zeros = [swim_speed(chain, fi) for fi in f]
    np.testing.assert_allclose(curves.equilibrium, zeros, rtol=1e-9)
    h = 1e-4
    slopes = [(alpha_eq3(chain, HZ * fi, v + h) - alpha_eq3(chain, HZ * fi, v - h)) / (2 * h)
              for fi, v in zip(f, zeros)]
    np.testing.assert_allclose(curves.slope, slopes, rtol=1e-5)
    assert np.all(curves.slope < 0) and np.all(curves.equilibrium < 0)  # Fig. 4: stable, towards -x
    assert curves.equilibrium[1] == pytest.approx(-0.065, rel=0.05)  # Fig. 2's swim speed at 2 Hz


def test_speed_response_gives_speed_joint_amplitudes_and_phase_lag(chain):
    f = np.array([1.0, 2.5, 3.2, 5.0])
    resp = speed_response(chain, f)
    vx = np.array([swim_speed(chain, fi) for fi in f])
    np.testing.assert_allclose(resp.vx, vx, rtol=1e-9)
    np.testing.assert_allclose(resp.speed, -vx, rtol=1e-9)
    phi = np.array([chain.C @ theta_hat(chain, HZ * fi, v) for fi, v in zip(f, vx)])
    np.testing.assert_allclose(resp.phi_amplitude_deg, np.degrees(np.abs(phi)), rtol=1e-8)
    np.testing.assert_allclose(resp.phase_lag_deg, np.degrees(np.angle(phi[:, 0] / phi[:, 1])), atol=1e-7)
    np.testing.assert_array_equal(resp.f, f)


def test_speed_response_uses_the_drive_amplitude_given(chain):
    f = np.array([2.0, 3.0])
    resp = speed_response(chain, f, amplitude=10e-6)
    np.testing.assert_allclose(resp.vx, [swim_speed(chain, fi, 10e-6) for fi in f], rtol=1e-9)


def test_peak_speed_frequency_is_the_maximum_of_the_swim_speed(chain):
    f_peak, v_peak = peak_speed_frequency(chain)
    f_ref, v_ref = best_frequency(chain, 2.5, 4.0)
    assert f_peak == pytest.approx(f_ref, abs=1e-4)
    assert v_peak == pytest.approx(v_ref, rel=1e-8)
    assert 3.0 <= f_peak <= 3.35 and v_peak == pytest.approx(0.09, abs=0.005)  # Fig. 5: near 3 Hz, ~0.09 m/s
    phi = chain.C @ theta_hat(chain, HZ * f_peak, -v_peak)
    assert abs(phi[0]) == pytest.approx(abs(phi[1]), rel=0.1)  # |phi1| ~ |phi2| at the peak
    assert np.degrees(np.angle(phi[0] / phi[1])) == pytest.approx(120, abs=10)


def test_peak_speed_frequency_stays_in_its_bounds(chain):
    # above the peak the speed falls, so on [4, 8] Hz the best is the lower bound
    f_peak, v_peak = peak_speed_frequency(chain, 4.0, 8.0)
    assert f_peak == pytest.approx(4.0, abs=1e-4)
    assert v_peak == pytest.approx(-swim_speed(chain, f_peak), rel=1e-9)


def dry_antiresonance(chain: LinkChain, lo: float, hi: float) -> float:
    """Zero of the (real) dry P(jw) = B^T (C^T K C - J w^2)^-1 B between the two resonances."""
    B = np.array([1.0, -1.0, 0.0])
    return brentq(lambda f: B @ np.linalg.solve(chain.spring - chain.J * (HZ * f) ** 2, B), lo, hi, xtol=1e-13)


def test_mass_study_undamped_frequencies_and_peak(chain):
    r = np.array([0.0, 0.3, 0.6])
    study = mass_study(r)
    assert study.wet_dip_speeds == (0.0, -0.05, -0.1)
    for i, ri in enumerate(r):
        params = ChainParameters(masses=mass_perturbation(ri))
        assert sum(params.masses) == pytest.approx(0.0013, rel=1e-12)  # the total mass is kept
        dry = LinkChain(ChainParameters(masses=params.masses, water=False))
        modes = np.sqrt(eigh(dry.spring, dry.J, eigvals_only=True)[1:]) / HZ
        np.testing.assert_allclose(study.f_resonance[i], modes, rtol=1e-9)
        anti = dry_antiresonance(dry, modes[0] + 1e-3, modes[1] - 1e-3)
        assert study.f_antiresonance[i] == pytest.approx(anti, rel=1e-9)
        f_ref, _ = best_frequency(LinkChain(params), 1.0, 8.0)
        assert study.f_peak[i] == pytest.approx(f_ref, abs=1e-4)
    np.testing.assert_allclose(study.f_resonance[0], [2.5, 5.8], rtol=0.03)  # Fig. 3, r = 0
    assert study.f_antiresonance[0] == pytest.approx(3.2, rel=0.03)


def test_mass_study_wet_dip_and_peak_near_the_antiresonance_for_small_r():
    # Fig. 6: for r <= 0.44 a wet dip near w_a exists and w_peak is close to w_a; above 0.44 the dip vanishes
    study = mass_study(np.array([0.0, 0.42, 0.46, 0.8]))
    np.testing.assert_array_equal(study.wet_dip, [True, True, False, False])
    np.testing.assert_allclose(study.f_peak[:2], study.f_antiresonance[:2], rtol=0.05)
