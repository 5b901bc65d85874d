"""antiresonance.cpg_design: section 4's harmonic balance on a measured P, and the RIO + W design
that lands the predicted closed-loop frequency on the measured first anti-resonance."""

import math

import numpy as np
import pytest
from scipy.optimize import minimize_scalar

from antiresonance.blocks.chain_dynamics import ChainParameters, LinkChain
from antiresonance.cpg_design import DesignError, design_rio, phase_balance_frequencies, predicted_frequency
from antiresonance.design_loop import ENTRAINMENT_BAND, GOAL_MARGIN, fastest_goal
from antiresonance.paper import harmonic_balance
from orchestrator.identify.features import find_features, refine
from orchestrator.identify.interpolant import ResponseInterpolant, with_feature_samples
from orchestrator.identify.steady_state import SettleCriteria, measure_frequency_response, measure_sine_response
from tests.fixtures.lti_systems import chain_state_space, lsim_simulate

HZ = 2 * np.pi
PAPER_LAG = (math.sqrt(2), 1 / (7 * math.pi))  # W = sqrt(2)/(1 + s/(7 pi)), corner 3.5 Hz


class ExactResponse:
    """The model's P(j 2 pi f) at a fixed swim speed, standing in for a measurement."""

    band = (0.3, 12.0)

    def __init__(self, chain: LinkChain, vx: float = 0.0):
        self.chain, self.vx = chain, vx

    def at_hz(self, f):
        return self.chain.transfer(HZ * np.atleast_1d(f), self.vx)


def even_chain(n: int, water: bool = True) -> LinkChain:
    return LinkChain(ChainParameters(masses=(0.0013 / n,) * n, water=water))


COARSE_GRID = np.arange(0.5, 8.01, 0.5)


def first_dip(response, grid=COARSE_GRID):
    """The first anti-resonance as orchestrator.identify finds it: coarse grid, then refined."""
    dips = [x for x in find_features(grid, response.at_hz(grid)) if x.kind == "dip"]
    return refine(dips[0], response.at_hz, rtol=1e-7)


def exact_first_dip(chain: LinkChain, vx: float, lo: float, hi: float) -> float:
    gain = lambda f: abs(chain.transfer(HZ * f, vx)[0])  # noqa: E731
    return minimize_scalar(gain, bounds=(lo, hi), method="bounded", options={"xatol": 1e-10}).x


def test_design_for_the_3_link_chain_predicts_its_anti_resonance():
    response = ExactResponse(even_chain(3))
    dip = first_dip(response)
    assert dip.frequency == pytest.approx(exact_first_dip(response.chain, 0.0, 2.5, 4.0), rel=1e-6)
    design = design_rio(response, dip)
    assert design.predicted_hz == pytest.approx(3.26, rel=0.02)  # the dry anti-resonance (paper: 3.2 Hz)
    assert design.predicted_hz == pytest.approx(dip.frequency, rel=1e-6)
    assert design.other_crossings_hz == ()  # no second balance the loop could settle on instead
    assert design.h < 0 and design.f_o < 0.05 * design.target_hz  # negative feedback, small f_o
    # the lag closes the phase gap: angle(W P) = angle R^-1 at the target, |W| = 1 there
    w = design.k / (1 + 1j * HZ * dip.frequency * design.T)
    loop_phase = np.angle(w * response.at_hz(dip.frequency)[0])
    assert loop_phase == pytest.approx(harmonic_balance.rio_inverse_phase(np.array([dip.frequency]), design.f_o,
                                                                          -1.0)[0], abs=1e-9)
    assert abs(w) == pytest.approx(1.0, rel=1e-12)


def test_at_a_swim_speed_the_design_is_the_papers_filter():
    # v_x = -0.05 m/s (the middle of Fig. 3's wet curves): corner ~3.5 Hz and k ~ sqrt(2), f_o ~ 0.1 Hz
    response = ExactResponse(even_chain(3), vx=-0.05)
    design = design_rio(response, first_dip(response))
    assert 1 / (HZ * design.T) == pytest.approx(3.5, rel=0.05)
    assert design.k == pytest.approx(math.sqrt(2), rel=0.05)
    assert design.f_o == pytest.approx(0.1, rel=0.05)
    assert design.g == pytest.approx(1e-5) and design.h == pytest.approx(-1e3)  # the paper's g, h


@pytest.mark.parametrize("n", [4, 5])
def test_design_for_longer_chains_predicts_their_first_anti_resonance(n):
    chain = even_chain(n)
    response = ExactResponse(chain)
    dip = first_dip(response)
    exact = exact_first_dip(chain, 0.0, 1.0, 3.0)
    assert dip.frequency == pytest.approx(exact, rel=1e-6)
    design = design_rio(response, dip)
    assert design.predicted_hz == pytest.approx(exact, rel=0.02)
    assert design.other_crossings_hz == ()
    # its own anti-resonance, not the 3-link chain's; in water it sits below the dry one
    dry = even_chain(n, water=False).undamped_antiresonances()[0]
    assert exact < dry and abs(exact / 3.26 - 1) > 0.2
    assert 0 < design.T and design.k > 1


def test_harmonic_balance_on_a_measured_grid_matches_the_models():
    # the paper's three loops (section 4), P measured on a 0.1 Hz grid at v_x = -0.05 m/s
    chain, vx = even_chain(3), -0.05
    f = np.arange(0.3, 12.0, 0.1)
    measured = ResponseInterpolant(f, chain.transfer(HZ * f, vx))
    for f_o, sign, lag in ((0.1, -1, PAPER_LAG), (0.1, -1, None), (12.0, +1, None)):
        model = harmonic_balance.predicted_frequency(chain, f_o, sign, lag, iterations=1)  # P at v_x = -0.05
        got = predicted_frequency(measured, f_o, sign, lag, near=model)
        assert got == pytest.approx(model, rel=2e-3), (f_o, sign, lag)
    assert 2.6 < predicted_frequency(measured, 0.1, -1, PAPER_LAG) < 3.5  # near the anti-resonance
    assert 5.5 < predicted_frequency(measured, 0.1, -1, None, near=5.7) < 6.0  # "a little below 6 Hz"
    assert 3.5 < predicted_frequency(measured, 12.0, +1, None, near=4.0) < 4.5  # "around 4 Hz"


def test_phase_balance_frequencies_are_exact_crossings():
    response = ExactResponse(even_chain(3), vx=-0.05)
    crossings = phase_balance_frequencies(response, 0.1, -1.0, PAPER_LAG)
    assert crossings.size >= 1
    for f in crossings:
        loop = response.at_hz(f)[0] * PAPER_LAG[0] / (1 + 1j * HZ * f * PAPER_LAG[1])
        target = harmonic_balance.rio_inverse_phase(np.array([f]), 0.1, -1.0)[0]
        assert abs(np.angle(loop * np.exp(-1j * target))) < 1e-9


def test_design_from_a_simulated_measurement_of_the_linearised_chain():
    chain = even_chain(3)
    simulate = lsim_simulate(chain_state_space(chain), samples_per_period=200)
    criteria = SettleCriteria(amplitude_rtol=1e-5, phase_atol_deg=1e-3)
    grid = np.arange(0.5, 8.01, 0.25)
    measured = measure_frequency_response(simulate, grid, ["y"], criteria=criteria)

    def measure(fs):
        return np.array([measure_sine_response(simulate, f, ["y"], criteria=criteria).outputs["y"].response
                         for f in fs])

    dip = refine([x for x in find_features(grid, measured.complex("y"), noise=1e-5) if x.kind == "dip"][0], measure)
    interpolant = ResponseInterpolant(*with_feature_samples(grid, measured.complex("y"), dip))
    design = design_rio(interpolant, dip)
    reference = design_rio(ExactResponse(chain), exact_first_dip(chain, 0.0, 2.5, 4.0))
    assert design.predicted_hz == pytest.approx(3.26, rel=0.02)
    assert design.predicted_hz == pytest.approx(reference.predicted_hz, rel=1e-3)
    assert design.T == pytest.approx(reference.T, rel=0.01) and design.k == pytest.approx(reference.k, rel=0.01)


class PhaseOnly:
    band = (0.5, 8.0)

    def __init__(self, phase_deg: float):
        self.phase = math.radians(phase_deg)

    def at_hz(self, f):
        return np.full(np.atleast_1d(f).shape, np.exp(1j * self.phase))


@pytest.mark.parametrize(("phase_deg", "why"), [(-150.0, "a phase lead"), (20.0, "more lag than a first-order")])
def test_a_target_no_first_order_lag_can_reach_is_refused_saying_why(phase_deg, why):
    with pytest.raises(DesignError, match=why):
        design_rio(PhaseOnly(phase_deg), 3.0)
    with pytest.raises(DesignError, match="outside the measured band"):
        design_rio(PhaseOnly(-50.0), 9.0)


def test_every_parameter_comes_with_a_one_line_reason():
    design = design_rio(ExactResponse(even_chain(3)), 3.231)
    assert set(design.explanation) == {"f_o", "h", "g", "mu", "T", "k"}
    assert all(why and "\n" not in why for why in design.explanation.values())
    assert len(design.summary().splitlines()) == 6
    assert design.rio_parameters == {"f_o": design.f_o, "mu": 1.2, "g": design.g, "h": design.h}
    assert design.filter_parameters == {"k": design.k, "T": design.T}


def test_the_loop_is_aimed_at_the_fastest_measured_frequency_within_the_entrainment_band():
    f = np.linspace(2.0, 5.0, 13)
    speed = -(0.08 - 0.01 * (f - 3.19) ** 2)  # a parabola: its vertex 3.19 Hz is found exactly
    inside = fastest_goal(3.25, f, speed)
    assert inside.frequency == pytest.approx(3.19, rel=1e-9) and inside.speed_peak == pytest.approx(3.19, rel=1e-9)
    outside = fastest_goal(3.374, f, speed)  # 3.19 Hz is 5.5 % below: the band's nearer edge, kept a margin inside
    assert outside.frequency == pytest.approx(3.374 * (1 - ENTRAINMENT_BAND + GOAL_MARGIN), rel=1e-12)
    above = fastest_goal(2.9, f, speed)
    assert above.frequency == pytest.approx(2.9 * (1 + ENTRAINMENT_BAND - GOAL_MARGIN), rel=1e-12)
    rising = fastest_goal(2.2, f[:3], -f[:3])  # fastest at the band's end (2.5 Hz): no extrapolation past it
    assert rising.speed_peak == 2.5 and rising.frequency == pytest.approx(2.2 * (1 + ENTRAINMENT_BAND - GOAL_MARGIN))
    assert fastest_goal(3.374).frequency == 3.374 and fastest_goal(3.374).speed_peak is None  # no speed measured
