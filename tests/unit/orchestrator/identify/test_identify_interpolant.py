"""orchestrator.identify.interpolant: a measured P(jw) on a grid used in place of the model's."""

import numpy as np
import pytest

from antiresonance.blocks.chain_dynamics import LinkChain
from orchestrator.identify.features import find_features, refine
from orchestrator.identify.interpolant import ResponseInterpolant, with_feature_samples
from tests.fixtures.lti_systems import notch_biquad, transfer_hz

HZ = 2 * np.pi


@pytest.mark.parametrize("vx", [0.0, -0.05])
def test_interpolant_of_the_wet_chain_on_a_0_1_hz_grid_is_its_transfer_function(vx):
    chain = LinkChain()
    f = np.arange(0.5, 10.01, 0.1)
    interpolant = ResponseInterpolant(f, chain.transfer(HZ * f, vx))
    fine = np.linspace(0.5, 10.0, 2001)
    exact = chain.transfer(HZ * fine, vx)
    got = interpolant(HZ * fine)
    np.testing.assert_allclose(np.abs(got), np.abs(exact), rtol=2e-4)
    np.testing.assert_allclose(np.angle(got / exact), 0, atol=np.radians(0.02))
    np.testing.assert_allclose(interpolant.at_hz(fine), got, rtol=1e-14)  # Hz and rad/s agree


def test_refinement_points_make_a_coarse_interpolant_exact_near_the_dip():
    system = notch_biquad(3.0, 0.05, 5.0, 0.05)
    f = np.arange(1.0, 8.01, 0.5)
    h = transfer_hz(system, f)
    dip = refine(find_features(f, h)[0], lambda q: transfer_hz(system, q), rtol=1e-6)
    coarse = ResponseInterpolant(f, h)
    merged = ResponseInterpolant(*with_feature_samples(f, h, dip))
    near = np.linspace(dip.frequency - 0.02, dip.frequency + 0.02, 101)  # where the refinement measured
    exact = transfer_hz(system, near)
    error_coarse = np.max(np.abs(coarse.at_hz(near) / exact - 1))
    error_merged = np.max(np.abs(merged.at_hz(near) / exact - 1))
    assert error_merged < 1e-3 and error_merged < error_coarse / 100
    assert len(merged.frequencies) == len(f) + dip.evaluations


def test_outside_the_measured_band_or_with_bad_points_it_refuses():
    f = np.linspace(1.0, 4.0, 7)
    interpolant = ResponseInterpolant(f, 1.0 / (1 + 1j * f))
    assert interpolant.band == (1.0, 4.0)
    with pytest.raises(ValueError, match="outside the measured band"):
        interpolant.at_hz([0.5, 2.0])
    with pytest.raises(ValueError, match="distinct"):
        ResponseInterpolant([1.0, 1.0, 2.0, 3.0], [1, 1, 1, 1])
    with pytest.raises(ValueError, match="non-zero"):
        ResponseInterpolant(f, np.zeros(7))
