"""Steady-state metrics of a sampled signal over a final window of a run.

Plain numpy on (time, signal) arrays, shared by sweeps and by the paper's analyses. Means and
phasors are taken over a whole number of periods ending at the last sample, so a periodic signal
gives its exact mean and fundamental no matter where the window starts. Time may be any
increasing grid; the FFT cross-check resamples it uniformly.

Errors are ValueError with a one-line message (a sweep records it as the variant's failure).
"""

from __future__ import annotations

import cmath
import math
from typing import NamedTuple

import numpy as np

# Crossings are counted with hysteresis: the de-meaned signal must go below -band and then above
# +band between two counted upward crossings, so noise near zero does not add crossings.
HYSTERESIS = 0.25  # band as a fraction of the half peak-to-peak


class Fundamental(NamedTuple):
    """The component A cos(2 pi f t + phase) of a signal at frequency f (phase in radians)."""

    amplitude: float
    phase: float


def final_window(time, signal, window: float | None) -> tuple[np.ndarray, np.ndarray]:
    """The samples with t >= t_end - window (all samples for window None)."""
    t = np.asarray(time, dtype=float)
    x = np.asarray(signal, dtype=float)
    if t.ndim != 1 or t.shape != x.shape:
        raise ValueError(f"time and signal must be 1-D arrays of one length, got {t.shape} and {x.shape}")
    if t.size < 2:
        raise ValueError("need at least 2 samples")
    if not np.all(np.isfinite(x)):
        raise ValueError("signal has non-finite values")
    if window is None:
        return t, x
    if not window > 0:
        raise ValueError(f"window must be > 0 s, got {window!r}")
    if window > t[-1] - t[0] + 1e-12:
        raise ValueError(f"window {window:g} s is longer than the run ({t[-1] - t[0]:g} s)")
    first = np.searchsorted(t, t[-1] - window - 1e-12 * max(1.0, abs(t[-1])))
    return t[first:], x[first:]


def upward_crossings(time, signal, level: float | None = None) -> np.ndarray:
    """Interpolated times where the signal rises through `level` (default: its mean), with
    hysteresis against noise: one crossing per excursion from below -band to above +band."""
    t, x = np.asarray(time, dtype=float), np.asarray(signal, dtype=float)
    x = x - (np.mean(x) if level is None else level)
    band = HYSTERESIS * 0.5 * (np.max(x) - np.min(x))
    if band == 0.0:
        return np.empty(0)
    low, high = x < -band, x > band
    extreme = np.flatnonzero(low | high)  # samples outside the band, in order
    is_high = high[extreme]
    rises = np.flatnonzero(~is_high[:-1] & is_high[1:])  # last low sample -> first high sample
    zero_up = np.flatnonzero((x[:-1] < 0.0) & (x[1:] >= 0.0))  # zero_up[i]: crossing in [i, i+1]
    crossings = []
    for k in rises:
        last_low, first_high = extreme[k], extreme[k + 1]
        # the last zero crossing before the signal leaves the band upwards
        n_before = np.searchsorted(zero_up, first_high)
        if n_before == 0 or zero_up[n_before - 1] < last_low:  # cannot happen for a rise through 0
            continue
        j = zero_up[n_before - 1]
        crossings.append(t[j] + (t[j + 1] - t[j]) * (-x[j]) / (x[j + 1] - x[j]))
    return np.asarray(crossings)


def crossing_frequency(time, signal, window: float | None = None) -> float:
    """1 / mean period between the first and last upward crossing in the window."""
    t, x = final_window(time, signal, window)
    up = upward_crossings(t, x)
    if up.size < 2:
        raise ValueError(f"signal does not oscillate in the window ({up.size} upward crossings)")
    return float((up.size - 1) / (up[-1] - up[0]))


def spectral_peak_frequency(time, signal, window: float | None = None) -> float:
    """The strongest line of the Hann-windowed, zero-padded spectrum, refined by a parabola
    through the log magnitudes around the peak (independent of zero crossings)."""
    t, x = final_window(time, signal, window)
    uniform = np.linspace(t[0], t[-1], t.size)
    x = np.interp(uniform, t, x)
    x = (x - np.mean(x)) * np.hanning(x.size)
    n_fft = 1 << int(math.ceil(math.log2(8 * x.size)))
    magnitude = np.abs(np.fft.rfft(x, n_fft))
    dt = (t[-1] - t[0]) / (t.size - 1)
    k = int(np.argmax(magnitude[1:])) + 1
    if k + 1 >= magnitude.size or magnitude[k] == 0.0:
        raise ValueError("signal has no spectral peak")
    a, b, c = np.log(magnitude[k - 1 : k + 2] + 1e-300)
    offset = 0.5 * (a - c) / (a - 2 * b + c) if a - 2 * b + c != 0 else 0.0
    return float((k + offset) / (n_fft * dt))


def dominant_frequency(time, signal, window: float | None = None) -> float:
    """The oscillation frequency in Hz: mean period between upward crossings of the de-meaned
    signal (precise), checked against the spectral peak (robust). Where the two disagree by more
    than the spectral resolution the crossings are miscounted (several per period, or a drifting
    signal) and the spectral peak is returned."""
    t, x = final_window(time, signal, window)
    spectral = spectral_peak_frequency(t, x)
    try:
        by_crossings = crossing_frequency(t, x)
    except ValueError:
        return spectral
    resolution = 1.0 / (t[-1] - t[0])
    return by_crossings if abs(by_crossings - spectral) <= resolution else spectral


def _whole_periods(t: np.ndarray, frequency: float) -> float:
    """Start time of the longest run of whole periods that ends at t[-1]."""
    if not (math.isfinite(frequency) and frequency > 0):
        raise ValueError(f"frequency must be a finite value > 0 Hz, got {frequency!r}")
    periods = math.floor((t[-1] - t[0]) * frequency * (1 + 1e-12))
    if periods < 1:
        raise ValueError(f"window {t[-1] - t[0]:g} s holds no whole period of {frequency:g} Hz")
    return t[-1] - periods / frequency


def _integral_from(t: np.ndarray, x: np.ndarray, start: float) -> float:
    """Trapezoidal integral of x over [start, t[-1]], the first partial interval interpolated."""
    i = int(np.searchsorted(t, start))
    if i == 0:
        return float(np.trapezoid(x, t))
    x_start = x[i - 1] + (x[i] - x[i - 1]) * (start - t[i - 1]) / (t[i] - t[i - 1])
    return float(np.trapezoid(x[i:], t[i:]) + 0.5 * (x_start + x[i]) * (t[i] - start))


def mean_over_periods(time, signal, frequency: float | None = None, window: float | None = None) -> float:
    """Mean over the whole periods of `frequency` that end the window (frequency None: its own
    dominant frequency)."""
    t, x = final_window(time, signal, window)
    if frequency is None:
        frequency = dominant_frequency(t, x)
    start = _whole_periods(t, frequency)
    return float(_integral_from(t, x, start) / (t[-1] - start))


def phasor(time, signal, frequency: float, window: float | None = None) -> complex:
    """X with signal ~ Re(X exp(j 2 pi f t)) + mean, by projection over whole periods."""
    t, x = final_window(time, signal, window)
    start = _whole_periods(t, frequency)
    omega = 2 * math.pi * frequency
    span = t[-1] - start
    real = _integral_from(t, x * np.cos(omega * t), start)
    imag = _integral_from(t, x * np.sin(omega * t), start)
    return complex(2.0 * real / span, -2.0 * imag / span)


def fundamental(time, signal, frequency: float | None = None, window: float | None = None) -> Fundamental:
    """Amplitude and phase (radians, in A cos(2 pi f t + phase)) of the signal at `frequency`
    (None: its own dominant frequency)."""
    t, x = final_window(time, signal, window)
    if frequency is None:
        frequency = dominant_frequency(t, x)
    x_hat = phasor(t, x, frequency)
    return Fundamental(abs(x_hat), math.atan2(x_hat.imag, x_hat.real))


def phase_lag(time, signal, reference, frequency: float | None = None, window: float | None = None) -> float:
    """How far `signal` lags behind `reference` at `frequency` (None: the reference's dominant
    frequency), in degrees within (-180, 180]."""
    t, x = final_window(time, signal, window)
    _, r = final_window(time, reference, window)
    if frequency is None:
        frequency = dominant_frequency(t, r)
    lag = math.degrees(cmath.phase(phasor(t, r, frequency) / phasor(t, x, frequency)))
    return 180.0 if lag == -180.0 else lag


class Periodicity(NamedTuple):
    """Cycle-to-cycle spread of the period (max - min over the mean period) and of the peak height
    (max - min over the half peak-to-peak of the signal)."""

    cycles: int
    period_spread: float
    peak_spread: float


def periodicity(time, signal, window: float | None = None) -> Periodicity:
    """Spread of the cycles between successive upward crossings in the window."""
    t, x = final_window(time, signal, window)
    up = upward_crossings(t, x)
    if up.size < 3:
        return Periodicity(max(up.size - 1, 0), math.inf, math.inf)
    periods = np.diff(up)
    x = x - np.mean(x)
    bounds = np.searchsorted(t, up)
    peaks = np.array([_peak(t, x, a, b) for a, b in zip(bounds[:-1], bounds[1:], strict=True)])
    half_range = 0.5 * (np.max(x) - np.min(x))
    return Periodicity(
        periods.size,
        float((periods.max() - periods.min()) / periods.mean()),
        float((peaks.max() - peaks.min()) / half_range),
    )


def _peak(t: np.ndarray, x: np.ndarray, a: int, b: int) -> float:
    """The largest value of x over rows a..b-1, refined by the parabola through the largest row and
    its neighbours: sampled rows miss a peak by up to 1 - cos(pi / rows per period) (1.6 % at 17
    rows), so coarse rows alone would make a periodic signal's peaks look uneven."""
    i = a + int(np.argmax(x[a:b]))
    if i == 0 or i == len(x) - 1:
        return float(x[i])
    (t0, _, t2), (x0, x1, x2) = t[i - 1:i + 2] - t[i], x[i - 1:i + 2]
    if not t0 < 0 < t2:  # a repeated time (a run's last row at its end time): no parabola
        return float(x1)
    # the parabola through the three rows, in local time s = t - t[i]: x1 + c1 s + c2 s^2
    d0, d2 = (x0 - x1) / t0, (x2 - x1) / t2
    c2 = (d2 - d0) / (t2 - t0)
    c1 = d0 - c2 * t0
    if c2 >= 0:  # not a maximum (flat or a kink): the row itself
        return float(x1)
    s_peak = min(max(-c1 / (2 * c2), t0), t2)  # the vertex, kept between the neighbours
    return float(x1 + c1 * s_peak + c2 * s_peak ** 2)


def is_periodic(time, signal, window: float | None = None, tolerance: float = 0.01, min_cycles: int = 3) -> bool:
    """True when the window holds at least `min_cycles` cycles whose periods and peak heights
    vary by less than `tolerance` (relative): false for quasi-periodic or chaotic runs."""
    p = periodicity(time, signal, window)
    return p.cycles >= min_cycles and p.period_spread < tolerance and p.peak_spread < tolerance


def ripple(time, signal, frequency: float | None = None, window: float | None = None) -> float:
    """Peak-to-peak over |mean| in the window, the mean over whole periods (frequency None: the
    signal's own dominant frequency)."""
    t, x = final_window(time, signal, window)
    mean = mean_over_periods(t, x, frequency)
    if mean == 0.0:
        raise ValueError("ripple of a signal with zero mean is undefined")
    return float((np.max(x) - np.min(x)) / abs(mean))
