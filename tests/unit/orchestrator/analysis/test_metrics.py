"""Steady-state metrics against closed forms of synthetic signals."""

from __future__ import annotations

import math

import numpy as np
import pytest

from orchestrator.analysis import metrics

T = np.arange(0.0, 10.0 + 5e-4, 1e-3)  # 10 s at 1 ms, like a co-simulation record
F = 2.37  # Hz: 5 s hold 11.85 periods, so a window is never a whole number of periods
MEAN, AMP, PHASE = 0.3, 1.7, 0.4


def sine(t=T, f=F, mean=MEAN, amp=AMP, phase=PHASE):
    return mean + amp * np.cos(2 * math.pi * f * t + phase)


def test_frequency_of_a_sine_is_exact_by_crossings_and_by_spectrum():
    assert metrics.dominant_frequency(T, sine(), window=5.0) == pytest.approx(F, rel=1e-7)
    assert metrics.crossing_frequency(T, sine(), window=5.0) == pytest.approx(F, rel=1e-7)
    # the FFT cross-check is independent and coarser, but well below 0.1 %
    assert metrics.spectral_peak_frequency(T, sine(), window=5.0) == pytest.approx(F, rel=1e-5)


def test_mean_over_whole_periods_is_exact_where_a_plain_mean_is_biased():
    _, x = metrics.final_window(T, sine(), 5.0)
    assert abs(np.mean(x) - MEAN) > 1e-3  # 11.85 periods: the plain mean misses by ~1e-2
    assert metrics.mean_over_periods(T, sine(), window=5.0) == pytest.approx(MEAN, abs=1e-8)
    assert metrics.mean_over_periods(T, sine(), frequency=F, window=5.0) == pytest.approx(MEAN, abs=1e-8)


def test_fundamental_amplitude_and_phase_of_a_sine():
    amp, phase = metrics.fundamental(T, sine(), window=5.0)
    assert amp == pytest.approx(AMP, rel=1e-7)
    assert phase == pytest.approx(PHASE, abs=1e-6)
    # a second harmonic does not leak into the projection at the fundamental
    with_harmonic = sine() + 0.5 * np.cos(2 * math.pi * 2 * F * T)
    assert metrics.fundamental(T, with_harmonic, frequency=F, window=5.0).amplitude == pytest.approx(AMP, rel=1e-6)


def test_metrics_on_an_irregular_time_grid():
    rng = np.random.default_rng(7)
    t = np.concatenate([[0.0], np.sort(rng.uniform(0.0, 10.0, 10_000)), [10.0]])
    assert metrics.dominant_frequency(t, sine(t), window=5.0) == pytest.approx(F, rel=1e-6)
    assert metrics.mean_over_periods(t, sine(t), window=5.0) == pytest.approx(MEAN, abs=1e-4)
    assert metrics.fundamental(t, sine(t), frequency=F, window=5.0).amplitude == pytest.approx(AMP, rel=1e-4)


def test_noise_near_zero_does_not_add_crossings():
    noisy = sine() + 0.05 * np.random.default_rng(1).standard_normal(T.size)
    assert metrics.dominant_frequency(T, noisy, window=5.0) == pytest.approx(F, rel=1e-3)
    assert metrics.mean_over_periods(T, noisy, frequency=F, window=5.0) == pytest.approx(MEAN, abs=3e-3)
    assert metrics.fundamental(T, noisy, frequency=F, window=5.0).amplitude == pytest.approx(AMP, rel=3e-3)


def test_square_wave_frequency_fundamental_mean_and_ripple():
    f, a, offset = 1.3, 2e-5, 1e-5
    square = offset + a * np.sign(np.sin(2 * math.pi * f * T))
    assert metrics.dominant_frequency(T, square, window=5.0) == pytest.approx(f, rel=1e-3)
    amp, phase = metrics.fundamental(T, square, frequency=f, window=5.0)
    assert amp == pytest.approx(4 * a / math.pi, rel=1e-4)  # Fourier series of a square wave
    assert phase == pytest.approx(-math.pi / 2, abs=1e-3)  # sin = cos(. - pi/2)
    assert metrics.mean_over_periods(T, square, frequency=f, window=5.0) == pytest.approx(offset, rel=1e-3)
    assert metrics.ripple(T, square, frequency=f, window=5.0) == pytest.approx(2 * a / offset, rel=1e-3)


def test_strongest_line_wins_when_crossings_are_ambiguous():
    # the 6 Hz line is the strongest: crossings counted at 2 Hz disagree with the spectrum
    x = np.sin(2 * math.pi * 2 * T) + 1.5 * np.sin(2 * math.pi * 6 * T)
    assert metrics.dominant_frequency(T, x, window=5.0) == pytest.approx(6.0, rel=1e-4)


def test_phase_lag_in_degrees_wrapped_to_half_turn():
    ref = np.cos(2 * math.pi * F * T)
    lagging = 0.5 * np.cos(2 * math.pi * F * T - math.radians(90))
    assert metrics.phase_lag(T, lagging, ref, window=5.0) == pytest.approx(90.0, abs=1e-5)
    leading = np.cos(2 * math.pi * F * T + math.radians(30))
    assert metrics.phase_lag(T, leading, ref, window=5.0) == pytest.approx(-30.0, abs=1e-5)
    far = np.cos(2 * math.pi * F * T - math.radians(200))
    assert metrics.phase_lag(T, far, ref, window=5.0) == pytest.approx(-160.0, abs=1e-5)


def test_periodic_sine_and_square_but_not_quasi_periodic_or_decaying():
    assert metrics.is_periodic(T, sine(), window=5.0)
    # upward crossings at f t = k - 0.25 - 0.4/(2 pi): k = 13..24 lie in f t = [11.85, 23.7], but the
    # last one, 6 ms before the end, is not confirmed by the signal leaving the hysteresis band
    assert metrics.periodicity(T, sine(), window=5.0).cycles == 10
    assert metrics.is_periodic(T, np.sign(np.sin(2 * math.pi * 1.3 * T)), window=5.0)
    assert metrics.is_periodic(T, sine() + 2e-3 * np.random.default_rng(2).standard_normal(T.size), window=5.0)
    incommensurate = np.sin(2 * math.pi * 2 * T) + 0.5 * np.sin(2 * math.pi * 2 * math.sqrt(2) * T)
    assert not metrics.is_periodic(T, incommensurate, window=8.0)
    decaying = np.exp(-0.2 * T) * np.sin(2 * math.pi * 2 * T)
    p = metrics.periodicity(T, decaying, window=5.0)
    assert p.period_spread < 1e-3 and p.peak_spread > 0.4  # peaks e^(-0.2 t) fall by half over 3.5 s
    assert not metrics.is_periodic(T, decaying, window=5.0)
    assert not metrics.is_periodic(T, sine(), window=0.8)  # fewer than 3 cycles


def test_ripple_of_a_swimming_speed():
    vx = -0.065 + 0.01 * np.cos(2 * math.pi * 4 * T)  # mean speed with its 2f ripple
    assert metrics.ripple(T, vx, window=5.0) == pytest.approx(0.02 / 0.065, rel=1e-5)


@pytest.mark.parametrize(
    ("call", "message"),
    [
        (lambda: metrics.dominant_frequency(T, np.full(T.size, 2.0), window=5.0), "no spectral peak"),
        (lambda: metrics.crossing_frequency(T, np.full(T.size, 2.0), window=5.0), "does not oscillate"),
        (lambda: metrics.mean_over_periods(T, sine(), window=20.0), "longer than the run"),
        (lambda: metrics.mean_over_periods(T, sine(), frequency=0.1, window=5.0), "no whole period"),
        (lambda: metrics.mean_over_periods(T, sine(), frequency=float("nan"), window=5.0), "finite value > 0"),
        (lambda: metrics.ripple(T, np.sin(2 * math.pi * 2 * T), frequency=2.0, window=5.0), "zero mean"),
        (lambda: metrics.fundamental(T, np.where(T > 9, np.nan, 0.0), window=5.0), "non-finite"),
    ],
)
def test_bad_inputs_raise_value_errors(call, message):
    with pytest.raises(ValueError, match=message):
        call()


def test_a_sine_sampled_coarsely_is_still_periodic():
    """5.7 Hz sampled every 10 ms (17.5 rows a period, so the rows fall on every phase): the rows'
    own maxima spread by up to 1 - cos(pi / 17.5) = 1.6 %, the refined peaks by far less."""
    t = np.arange(0.0, 10.0 + 1e-9, 0.01)
    x = np.sin(2 * math.pi * 5.7 * t)
    bounds = np.searchsorted(t, np.arange(0.0, 10.0, 1 / 5.7))
    raw = [x[a:b].max() for a, b in zip(bounds[:-1], bounds[1:])]
    assert max(raw) - min(raw) > 0.01  # the rows alone would call it aperiodic
    p = metrics.periodicity(t, x, window=8.0)
    assert p.peak_spread < 2e-3 and p.period_spread < 2e-3
    assert metrics.is_periodic(t, x, window=8.0)
    # a run ended by an FMU may repeat its last time in a row of its own: no parabola through it
    t2, x2 = np.append(t, t[-1]), np.append(x, x[-1])
    assert metrics.periodicity(t2, x2, window=8.0).cycles == p.cycles
