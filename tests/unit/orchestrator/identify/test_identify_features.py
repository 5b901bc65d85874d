"""orchestrator.identify.features: peaks and dips located between grid points and refined, against
closed-form extremes (a second-order resonator, a complex-zero/complex-pole biquad), against the
3-link chain's dry resonances / anti-resonance (LinkChain.transfer as the measurement), and from
steady-state measurements of lsim runs (the wet chain linearised, and the biquad)."""

import numpy as np
import pytest
import scipy.linalg
from scipy.optimize import minimize_scalar

from antiresonance.blocks.chain_dynamics import ChainParameters, LinkChain
from orchestrator.identify.features import find_features, refine
from orchestrator.identify.steady_state import SettleCriteria, measure_frequency_response, measure_sine_response
from tests.fixtures.lti_systems import (
    chain_state_space,
    lsim_simulate,
    notch_biquad,
    notch_biquad_extremes_hz,
    resonator,
    resonator_peak_hz,
    transfer_hz,
)

HZ = 2 * np.pi


def oracle(system):
    return lambda f: transfer_hz(system, f)


def test_resonator_peak_is_located_between_grid_points_and_refined_to_its_closed_form():
    system, exact = resonator(2.0, 0.05), resonator_peak_hz(2.0, 0.05)
    f = np.arange(0.5, 4.01, 0.25)
    (peak,) = find_features(f, transfer_hz(system, f))
    assert peak.kind == "peak" and peak.bracket[0] < exact < peak.bracket[1]
    assert abs(peak.frequency - exact) < abs(f[np.argmax(np.abs(transfer_hz(system, f)))] - exact)  # beats the grid
    refined = refine(peak, oracle(system), rtol=1e-7)
    assert refined.frequency == pytest.approx(exact, rel=1e-6)
    assert abs(refined.frequency - exact) <= 2 * refined.uncertainty  # the uncertainty is honest
    assert refined.gain == pytest.approx(1 / (2 * 0.05 * np.sqrt(1 - 0.05**2)), rel=1e-6)  # 1/(2 zeta sqrt(1-zeta^2))
    assert refined.evaluations <= 15 and len(refined.samples) == len(peak.samples) + refined.evaluations


@pytest.mark.parametrize(("zeta_z", "zeta_p"), [(0.05, 0.05), (0.2, 0.1), (0.0, 0.02)])
def test_biquad_dip_and_peak_are_refined_to_their_closed_forms(zeta_z, zeta_p):
    system = notch_biquad(3.0, zeta_z, 5.0, zeta_p)
    dip_hz, peak_hz = notch_biquad_extremes_hz(3.0, zeta_z, 5.0, zeta_p)
    f = np.arange(1.0, 8.01, 0.5)
    dip, peak = find_features(f, transfer_hz(system, f))
    assert (dip.kind, peak.kind) == ("dip", "peak")
    for feature, exact in ((dip, dip_hz), (peak, peak_hz)):
        assert feature.bracket[0] < exact < feature.bracket[1]
        refined = refine(feature, oracle(system), rtol=1e-7)
        assert refined.frequency == pytest.approx(exact, rel=1e-6), feature.kind
        assert abs(refined.frequency - exact) <= 2 * refined.uncertainty + 1e-12
    if zeta_z == 0.0:  # an undamped zero: the dip is the zero itself, gain 0
        assert dip_hz == pytest.approx(3.0, rel=1e-12)
        assert refine(dip, oracle(system), rtol=1e-7).gain < 1e-5


def test_closed_form_biquad_extremes_are_those_of_a_dense_grid():
    # the test's own closed form, checked once by brute force
    f = np.linspace(2.0, 7.0, 500_001)
    gain = np.abs(transfer_hz(notch_biquad(3.0, 0.05, 5.0, 0.05), f))
    dip_hz, peak_hz = notch_biquad_extremes_hz(3.0, 0.05, 5.0, 0.05)
    assert f[np.argmin(gain)] == pytest.approx(dip_hz, abs=2e-5)
    assert f[np.argmax(gain)] == pytest.approx(peak_hz, abs=2e-5)


def dry_chain_modes() -> tuple[np.ndarray, np.ndarray]:
    """Undamped resonances and anti-resonance (Hz) of the dry 3-link chain: generalized eigenproblems."""
    chain = LinkChain(ChainParameters(water=False))
    free = scipy.linalg.eigh(chain.spring, chain.J, eigvals_only=True)
    locked = np.array([[1.0, 0.0], [1.0, 0.0], [0.0, 1.0]])  # phi1 = 0: theta1 = theta2
    held = scipy.linalg.eigh(locked.T @ chain.spring @ locked, locked.T @ chain.J @ locked, eigvals_only=True)
    return np.sqrt(free[1:]) / HZ, np.sqrt(held[1:]) / HZ  # without the rigid rotation (eigenvalue 0)


def test_three_link_dry_resonances_and_antiresonance_from_a_coarse_grid():
    chain = LinkChain(ChainParameters(water=False))
    measure = lambda f: chain.transfer(HZ * np.asarray(f))  # noqa: E731
    f = np.arange(1.0, 8.01, 0.5)  # 15 points, 0.5 Hz apart
    features = [refine(x, measure, rtol=1e-6) for x in find_features(f, measure(f))]
    assert [x.kind for x in features] == ["peak", "dip", "peak"]
    located = [x.frequency for x in features]
    np.testing.assert_allclose(located, [2.51, 3.26, 5.84], rtol=5e-3)  # the brief's numbers (paper: 2.5, 3.2, 5.8)
    resonances, (antiresonance,) = dry_chain_modes()
    np.testing.assert_allclose(located, [resonances[0], antiresonance, resonances[1]], rtol=1e-5)
    assert features[1].gain < 1e-3 * np.abs(measure(f)).min()  # the dip is a zero of P
    assert sum(x.evaluations for x in features) <= 45


def test_dry_chain_located_tightly_and_honestly_when_samples_next_to_its_poles_never_settle():
    """As a sine measurement of the dry swimmer: no point within 0.06 Hz of an undamped pole
    settles (nan), gains and phases trusted to 1e-3 only; the campaign's 11 log-spaced points."""
    chain = LinkChain(ChainParameters(water=False))
    resonances, (antiresonance,) = dry_chain_modes()

    def measure(f):
        f = np.atleast_1d(np.asarray(f, dtype=float))
        h = chain.transfer(HZ * f)
        return np.where(np.min(np.abs(f[:, None] - resonances[None, :]), axis=1) < 0.06, np.nan, h)

    f = np.geomspace(2.15, 6.6, 11)
    features = [refine(x, measure, rtol=1e-3, max_passes=2) for x in find_features(f, measure(f), noise=1e-3)]
    for x, exact in zip(features, [resonances[0], antiresonance, resonances[1]], strict=True):
        assert abs(x.frequency - exact) <= x.uncertainty  # honest
        assert x.uncertainty <= 5e-3 * exact  # and tight
        assert x.frequency == pytest.approx(exact, rel=1e-3)


def test_wiggles_below_the_prominence_are_no_features():
    f = np.linspace(1.0, 5.0, 41)
    wobbly = 1.0 + 1e-4 * np.sin(37 * f)  # a flat gain with measurement-size ripple
    assert find_features(f, wobbly) == []
    assert len(find_features(f, wobbly, min_prominence=0.0)) > 2


def test_an_extreme_at_the_end_of_the_grid_is_not_a_feature():
    f = np.linspace(1.0, 3.0, 11)
    assert find_features(f, transfer_hz(resonator(3.5, 0.05), f)) == []


CRITERIA = SettleCriteria(amplitude_rtol=1e-5, phase_atol_deg=1e-3)


def measured_by_simulation(simulate):
    """measure(frequencies) -> complex responses, each from a steady-state sine run."""
    return lambda fs: np.array([measure_sine_response(simulate, f, ["y"], criteria=CRITERIA).outputs["y"].response
                                for f in fs])


def test_biquad_features_from_simulated_steady_states_within_0_1_percent():
    system = notch_biquad(3.0, 0.1, 5.0, 0.1)
    simulate = lsim_simulate(system, samples_per_period=400)
    grid = np.arange(1.0, 8.01, 0.5)
    measured = measure_frequency_response(simulate, grid, ["y"], criteria=CRITERIA)
    features = [refine(x, measured_by_simulation(simulate), rtol=1e-5)
                for x in find_features(grid, measured.complex("y"), noise=CRITERIA.amplitude_rtol)]
    exact = notch_biquad_extremes_hz(3.0, 0.1, 5.0, 0.1)
    for feature, expected in zip(features, exact, strict=True):
        assert feature.frequency == pytest.approx(expected, rel=1e-3)
        assert abs(feature.frequency - expected) <= 2 * feature.uncertainty


def test_wet_three_link_chain_features_from_simulated_steady_states():
    chain = LinkChain()  # in water, linearised at v_x = 0
    simulate = lsim_simulate(chain_state_space(chain), samples_per_period=400)
    grid = np.arange(1.0, 8.01, 0.5)
    measured = measure_frequency_response(simulate, grid, ["y"], criteria=CRITERIA)
    np.testing.assert_allclose(measured.complex("y"), chain.transfer(HZ * grid), rtol=2e-4)
    dip, peak = [refine(x, measured_by_simulation(simulate), rtol=1e-5)
                 for x in find_features(grid, measured.complex("y"), noise=CRITERIA.amplitude_rtol)]
    gain = lambda f: abs(chain.transfer(HZ * f)[0])  # noqa: E731
    exact_dip = minimize_scalar(gain, bounds=(2.5, 4.0), method="bounded", options={"xatol": 1e-9}).x
    exact_peak = minimize_scalar(lambda f: -gain(f), bounds=(4.5, 6.5), method="bounded", options={"xatol": 1e-9}).x
    assert (dip.kind, peak.kind) == ("dip", "peak")  # the 2.5 Hz resonance is damped away in water
    assert dip.frequency == pytest.approx(exact_dip, rel=1e-3)
    assert peak.frequency == pytest.approx(exact_peak, rel=1e-3)
    assert exact_dip == pytest.approx(3.23, abs=0.01)  # near the dry 3.26 Hz (paper: 3.2 Hz with or without fluid)
