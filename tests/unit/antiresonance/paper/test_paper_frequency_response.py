"""antiresonance.paper.frequency_response: Bode data of P(jw) (Fig. 3), its peaks and dips.

Expected values: analytic curves with a known vertex, P(jw) written from eq. (2) in the test, the
undamped modes from a generalized eigenproblem, and the paper's 2.5 / 5.8 / 3.2 Hz."""

from dataclasses import replace

import numpy as np
import pytest
from scipy.linalg import eigh
from scipy.optimize import brentq

from antiresonance.blocks.chain_dynamics import ChainParameters, LinkChain
from antiresonance.paper.frequency_response import Bode, bode_curves, local_extrema

HZ = 2 * np.pi
F = np.linspace(0.3, 9.0, 3481)  # dx = 0.0025 Hz, the grid of Fig. 3
DF = F[1] - F[0]


@pytest.fixture(scope="module")
def curves():
    return bode_curves(ChainParameters(), F)


def p_eq2(chain: LinkChain, f: np.ndarray, vx: float, water: bool = True) -> np.ndarray:
    """P(jw) = B^T (K - J w^2 + j w D)^-1 B with K = v_x c_o F^T + k_o C^T C (uniform chain)."""
    c_o = chain.c_o[0] if water else 0.0
    K = vx * c_o * chain.F.T + 2e-5 * chain.C.T @ chain.C
    D = chain.D if water else np.zeros_like(chain.D)
    B = np.array([1.0, -1.0, 0.0])
    return np.array([B @ np.linalg.solve(K - chain.J * w**2 + 1j * w * D, B) for w in HZ * f])


def test_local_extrema_finds_the_vertex_of_a_parabola_between_samples():
    x = np.linspace(0.0, 10.0, 41)  # dx = 0.25; the vertex 4.13 lies between samples
    y = 3.0 - 2.0 * (x - 4.13) ** 2
    np.testing.assert_allclose(local_extrema(x, y, "max"), [4.13], atol=1e-12)
    np.testing.assert_allclose(local_extrema(x, -y, "min"), [4.13], atol=1e-12)
    assert local_extrema(x, y, "min").size == 0


def test_local_extrema_ignores_monotone_curves_and_end_points():
    x = np.linspace(0.0, 1.0, 11)
    for y in (x, -x, (x - 1.0) ** 2):  # the last one has its minimum at the end point
        assert local_extrema(x, y, "max").size == 0
        assert local_extrema(x, y, "min").size == 0


def test_local_extrema_finds_lorentzian_peaks_and_dips():
    x = np.linspace(0.0, 10.0, 1001)  # dx = 0.01
    peak = 1.0 / ((x - 2.5037) ** 2 + 0.2**2)
    dip = 1.0 - 0.9 / (1.0 + ((x - 6.4071) / 0.3) ** 2)
    np.testing.assert_allclose(local_extrema(x, peak, "max"), [2.5037], atol=2e-5)
    np.testing.assert_allclose(local_extrema(x, dip, "min"), [6.4071], atol=2e-5)


def test_bode_phase_reads_as_a_lag_in_minus_270_to_90():
    f = np.linspace(0.01, 20.0, 2000)
    third_order = Bode("lag", 0.0, f, 1.0 / (1 + 1j * f) ** 3)  # phase -3 atan(f), down to about -257 deg
    np.testing.assert_allclose(third_order.phase_deg, -3 * np.degrees(np.arctan(f)), atol=1e-9)
    lead = Bode("lead", 0.0, f, 1 + 1j * f)  # +atan(f) <= 90: kept as it is
    np.testing.assert_allclose(lead.phase_deg, np.degrees(np.arctan(f)), atol=1e-9)
    np.testing.assert_array_equal(Bode("neg", 0.0, f, -np.ones(f.size, complex)).phase_deg, -180.0)


def test_bode_gain_phase_at_peaks_and_dips():
    f = np.linspace(0.0, 10.0, 1001)
    response = (1.0 / ((f - 4.2) ** 2 + 0.25) + 0.5) * np.exp(-1j * np.radians(10.0) * f)  # phase -10 deg/Hz
    b = Bode("x", 0.0, f, response)
    np.testing.assert_allclose(b.gain(30e-6), 30e-6 * np.abs(response), rtol=1e-15)
    assert b.phase_at(3.05) == pytest.approx(-30.5, abs=1e-9)
    np.testing.assert_allclose(b.peaks(), [4.2], atol=1e-4)
    assert b.dips().size == 0
    np.testing.assert_allclose(Bode("y", 0.0, f, 1 / response).dips(), [4.2], atol=1e-4)


def test_bode_curves_are_the_dry_curve_and_one_wet_curve_per_speed(curves):
    assert [c.label for c in curves] == ["without water", "water, v_x = 0 m/s", "water, v_x = -0.05 m/s",
                                         "water, v_x = -0.1 m/s"]
    assert [c.vx for c in curves] == [0.0, 0.0, -0.05, -0.1]
    wet = LinkChain()
    sample = slice(None, None, 97)  # every 97th frequency of the grid, in Hz: w = 2 pi f
    np.testing.assert_allclose(curves[0].response[sample], p_eq2(wet, F[sample], 0.0, water=False), rtol=1e-10)
    for c in curves[1:]:
        np.testing.assert_allclose(c.response[sample], p_eq2(wet, F[sample], c.vx), rtol=1e-10)


def test_dry_curve_has_the_undamped_resonances_and_the_anti_resonance(curves):
    chain = LinkChain(ChainParameters(water=False))
    modes = np.sqrt(eigh(chain.spring, chain.J, eigvals_only=True)[1:]) / HZ  # the first is the rigid mode
    np.testing.assert_allclose(curves[0].peaks(), modes, atol=DF / 4)
    np.testing.assert_allclose(modes, [2.5, 5.8], rtol=0.03)  # the paper, Fig. 3
    zero = brentq(lambda f: p_eq2(chain, np.array([f]), 0.0, water=False)[0].real, modes[0] + 0.01, modes[1] - 0.01)
    np.testing.assert_allclose(curves[0].dips(), [zero], atol=DF / 4)
    assert zero == pytest.approx(3.2, rel=0.03)


def test_wet_curves_lose_the_first_peak_and_read_minus_50_deg_at_3_hz(curves):
    for c in curves[1:]:
        assert not np.any(np.abs(c.peaks() - 2.5) < 0.75)  # the paper: no peak around 2.5 Hz
        assert c.phase_at(3.0) == pytest.approx(-50.0, abs=5.0)


def test_bode_curves_follow_the_parameters_given():
    # w ~ sqrt(k/J): four times the stiffness doubles, four times every mass halves, each dry frequency
    nominal = bode_curves(ChainParameters(), F, speeds=())[0]
    stiff = bode_curves(ChainParameters(stiffness=8e-5), F, speeds=())[0]
    heavy = bode_curves(replace(ChainParameters(), masses=(4 * 0.0013 / 3,) * 3), F, speeds=())[0]
    np.testing.assert_allclose(stiff.peaks(), 2 * nominal.peaks()[:1], atol=2 * DF)  # 11.7 Hz is off the grid
    np.testing.assert_allclose(stiff.dips(), 2 * nominal.dips(), atol=2 * DF)
    np.testing.assert_allclose(heavy.peaks(), nominal.peaks() / 2, atol=DF)
    np.testing.assert_allclose(heavy.dips(), nominal.dips() / 2, atol=DF)
