"""orchestrator.identify.steady_state against closed-form signals (steady state plus a known
transient, harmonics) and against scipy's lsim of a second-order resonator."""

import math

import numpy as np
import pytest

from orchestrator.identify.steady_state import (
    FrequencyResponse,
    SettleCriteria,
    measure_frequency_response,
    measure_sine_response,
    unwrap_degrees,
)
from tests.fixtures.lti_systems import lsim_simulate, resonator, transfer_hz

HZ = 2 * np.pi


def closed_form(gain: float, phase_deg: float, transient: float = 0.0, decay: float = 1.0, ringing_hz: float = 1.3,
                harmonics=(), samples_per_period: int = 250):
    """simulate(f, stop): y = gain sin(w t + phase) + transient exp(-t/decay) cos(2 pi ringing t)
    + sum of c sin(k w t + p) for (k, c, p) in harmonics; the run's calls are counted."""
    calls = []

    def simulate(f, stop):
        calls.append(stop)
        t = np.linspace(0.0, stop, int(math.ceil(stop * f * samples_per_period)) + 1)
        y = gain * np.sin(HZ * f * t + math.radians(phase_deg))
        y += transient * np.exp(-t / decay) * np.cos(HZ * ringing_hz * t)
        for k, c, p in harmonics:
            y += c * np.sin(k * HZ * f * t + p)
        return t, {"y": y}

    simulate.calls = calls
    return simulate


def test_gain_and_phase_of_a_steady_sine_are_exact():
    got = measure_sine_response(closed_form(0.7, -40.0), 2.0, input_amplitude=0.5).outputs["y"]
    assert got.gain == pytest.approx(1.4, rel=1e-9)
    assert got.amplitude == pytest.approx(0.7, rel=1e-9)
    assert got.phase_deg == pytest.approx(-40.0, abs=1e-7)
    assert got.settled and got.distortion < 1e-9
    assert got.response == pytest.approx(1.4 * np.exp(-1j * math.radians(40.0)), rel=1e-9)


def test_runs_get_longer_until_the_transient_has_died_away():
    criteria = SettleCriteria(amplitude_rtol=1e-4, phase_atol_deg=0.01, periods=5)
    simulate = closed_form(0.7, -40.0, transient=2.0, decay=3.0)
    got = measure_sine_response(simulate, 2.0, criteria=criteria)
    y = got.outputs["y"]
    assert got.settled and got.runs >= 2
    assert simulate.calls == [10.0 * 2**k for k in range(got.runs)]  # 4 x 5 periods of 2 Hz, then doubling
    assert y.amplitude_change <= 1e-4 and abs(y.phase_change_deg) <= 0.01
    # what remains of the transient is below the tolerance: the values are those of the steady state
    assert y.gain == pytest.approx(0.7, rel=1e-4)
    assert y.phase_deg == pytest.approx(-40.0, abs=0.01)
    # and the run before the last was not yet steady: no longer than needed
    shorter = SettleCriteria(amplitude_rtol=1e-4, phase_atol_deg=0.01, periods=5, max_time=got.stop_time / 2)
    assert not measure_sine_response(closed_form(0.7, -40.0, transient=2.0, decay=3.0), 2.0, criteria=shorter).settled


def test_gives_up_after_max_time_when_the_response_never_settles():
    criteria = SettleCriteria(max_time=50.0)
    simulate = closed_form(0.7, -40.0, transient=0.3, decay=math.inf, ringing_hz=2.13)  # undamped beat
    got = measure_sine_response(simulate, 2.0, criteria=criteria)
    assert not got.settled and not got.outputs["y"].settled
    assert simulate.calls == [10.0, 20.0, 40.0, 50.0]  # the last run is exactly max_time long
    assert got.stop_time == 50.0 and got.runs == 4


def test_harmonic_distortion_is_the_rms_of_harmonics_2_to_n_over_the_fundamental():
    harmonics = [(2, 0.05, 0.0), (3, 0.02, math.pi / 2), (4, 0.01, 1.0), (7, 0.3, 0.0)]  # 7 > N = 5: not counted
    got = measure_sine_response(closed_form(0.5, 10.0, harmonics=harmonics), 1.5).outputs["y"]
    assert got.distortion == pytest.approx(math.sqrt(0.05**2 + 0.02**2 + 0.01**2) / 0.5, rel=1e-6)
    assert got.gain == pytest.approx(0.5, rel=1e-9)  # harmonics do not leak into the fundamental


def test_gain_and_phase_relative_to_a_recorded_reference_input():
    def simulate(f, stop):
        t = np.linspace(0.0, stop, 4001)
        return t, {"u": 2.0 * np.sin(HZ * f * t + 0.5), "y": 3.0 * np.sin(HZ * f * t + 0.2) + 0.1}

    got = measure_sine_response(simulate, 1.0, reference="u")
    assert set(got.outputs) == {"y"}
    assert got.outputs["y"].gain == pytest.approx(1.5, rel=1e-6)  # the offset 0.1 is not the fundamental
    assert got.outputs["y"].phase_deg == pytest.approx(math.degrees(0.2 - 0.5), abs=1e-4)


def test_an_uneven_time_grid_gives_the_same_response():
    def simulate(f, stop):  # the sample times of a variable-step solver
        rng = np.random.default_rng(5)
        t = np.sort(np.concatenate([[0.0, stop], rng.uniform(0.0, stop, int(stop * f * 400))]))
        return t, {"y": 0.3 * np.sin(HZ * f * t - 1.0)}

    got = measure_sine_response(simulate, 3.0).outputs["y"]
    assert got.gain == pytest.approx(0.3, rel=1e-4)
    assert got.phase_deg == pytest.approx(math.degrees(-1.0), abs=0.01)


def test_an_output_that_stays_near_zero_counts_as_steady_with_an_absolute_tolerance():
    def simulate(f, stop):
        t = np.linspace(0.0, stop, 2001)
        return t, {"y": np.sin(HZ * f * t), "quiet": 1e-12 * np.cos(HZ * 0.77 * t)}

    loose = measure_sine_response(simulate, 1.0, criteria=SettleCriteria(amplitude_atol=1e-9, max_time=40.0))
    assert loose.settled
    assert not measure_sine_response(simulate, 1.0, criteria=SettleCriteria(max_time=40.0)).outputs["quiet"].settled


def test_resonator_simulated_by_lsim_matches_its_transfer_function_on_a_grid():
    system = resonator(2.0, 0.2)
    criteria = SettleCriteria(amplitude_rtol=1e-5, phase_atol_deg=1e-3)
    f = np.array([0.5, 1.0, 1.5, 2.0, 2.5, 3.0, 4.0, 6.0])
    measured = measure_frequency_response(lsim_simulate(system, samples_per_period=400), f, ["y"], criteria=criteria)
    exact = transfer_hz(system, f)
    assert measured.settled("y").all()
    np.testing.assert_allclose(measured.frequencies, f)
    # lsim's linear input interpolation costs ~(w dt)^2/12 = 2e-5 of the gain at 400 samples a period
    np.testing.assert_allclose(measured.gain("y"), np.abs(exact), rtol=1e-4)
    np.testing.assert_allclose(measured.phase_deg("y"), np.degrees(np.unwrap(np.angle(exact))), atol=0.01)
    assert measured.phase_deg("y")[-1] < -170  # a continuous lag from 0 towards -180, not wrapped
    assert np.all(measured.distortion("y") < 1e-4)  # linear


def test_unwrap_degrees_makes_a_curve_continuous_and_anchors_its_start():
    np.testing.assert_allclose(unwrap_degrees([170.0, -170.0, -150.0]), [170.0, 190.0, 210.0])
    np.testing.assert_allclose(unwrap_degrees([170.0, -170.0, -150.0], reference_deg=-180.0), [-190.0, -170.0, -150.0])
    np.testing.assert_allclose(unwrap_degrees([350.0, 10.0]), [-10.0, 10.0])


def test_merged_responses_are_ascending_and_the_newer_point_wins():
    a = measure_frequency_response(closed_form(1.0, 0.0), [1.0, 3.0])
    b = measure_frequency_response(closed_form(2.0, 0.0), [2.0, 3.0])
    merged = a.merged(b)
    assert isinstance(merged, FrequencyResponse)
    np.testing.assert_allclose(merged.frequencies, [1.0, 2.0, 3.0])
    np.testing.assert_allclose(merged.gain("y"), [1.0, 2.0, 2.0], rtol=1e-9)


def test_a_run_too_short_for_two_windows_is_refused():
    with pytest.raises(ValueError, match="fewer than 2 x 5 periods"):
        measure_sine_response(closed_form(1.0, 0.0), 1.0, first_stop=9.0, criteria=SettleCriteria(max_time=9.0))
    with pytest.raises(ValueError, match="frequency must be"):
        measure_sine_response(closed_form(1.0, 0.0), -1.0)


def test_an_averaged_signal_gives_its_mean_over_whole_periods_and_takes_no_part_in_settling():
    def simulate(f, stop):
        t = np.linspace(0.0, stop, int(stop * f * 400) + 1)
        # a speed: mean -0.07, a ripple at 2 f (no fundamental to settle) and a decaying transient
        return t, {"y": np.sin(HZ * f * t), "v": -0.07 + 0.02 * np.cos(2 * HZ * f * t) + 0.5 * np.exp(-t)}

    got = measure_sine_response(simulate, 2.0, ["y"], means=["v"])
    assert got.runs == 1 and set(got.outputs) == {"y"}  # y settled at once: v does not hold it back
    # the first run is 4 x 5 periods = 10 s; the mean is over its last 5 periods, 7.5-10 s
    assert got.means["v"] == pytest.approx(-0.07 + 0.5 * (math.exp(-7.5) - math.exp(-10.0)) / 2.5, rel=1e-6)
    assert measure_sine_response(simulate, 2.0, ["y"]).means == {}
