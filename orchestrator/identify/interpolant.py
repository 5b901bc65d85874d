"""A measured complex frequency response on a grid, as a callable H(j omega) between the points.

log|H| and the unwrapped phase are interpolated separately by cubic splines: both are smooth
where H is (real and imaginary parts swing through zero near a dip, log-gain and phase do not),
and the phase is continuous by construction. The grid may be uneven, e.g. a coarse sweep merged
with the points a feature refinement added (`with_feature_samples`). No extrapolation: outside
the measured band the interpolant raises ValueError.
"""

from __future__ import annotations

import numpy as np
from scipy.interpolate import CubicSpline

from .features import Feature


class ResponseInterpolant:
    """H(j 2 pi f) from samples (f in Hz, complex H); call with omega in rad/s, or use at_hz."""

    def __init__(self, frequencies, response):
        f = np.asarray(frequencies, dtype=float)
        h = np.asarray(response, dtype=complex)
        order = np.argsort(f)
        f, h = f[order], h[order]
        if f.ndim != 1 or f.shape != h.shape or f.size < 4:
            raise ValueError("need at least 4 (frequency, response) points")
        if np.any(np.diff(f) <= 0) or not np.all(np.isfinite(f)) or f[0] <= 0:
            raise ValueError("frequencies must be finite, > 0 Hz and distinct")
        if not np.all(np.isfinite(h)) or np.any(h == 0):
            raise ValueError("responses must be finite and non-zero (log-gain is interpolated)")
        self.frequencies, self.response = f, h
        self._log_gain = CubicSpline(f, np.log(np.abs(h)))
        self._phase = CubicSpline(f, np.unwrap(np.angle(h)))

    @property
    def band(self) -> tuple[float, float]:
        """(lowest, highest) measured frequency, Hz."""
        return float(self.frequencies[0]), float(self.frequencies[-1])

    def at_hz(self, f) -> np.ndarray:
        """H(j 2 pi f) for f in Hz (array in, array out)."""
        f = np.atleast_1d(np.asarray(f, dtype=float))
        lo, hi = self.band
        slack = 1e-12 * hi
        if np.any(f < lo - slack) or np.any(f > hi + slack):
            raise ValueError(f"frequencies outside the measured band [{lo:g}, {hi:g}] Hz")
        return np.exp(self._log_gain(f) + 1j * self._phase(f))

    def __call__(self, omega) -> np.ndarray:
        """H(j omega) for omega in rad/s, like a model's transfer function."""
        return self.at_hz(np.asarray(omega, dtype=float) / (2 * np.pi))


def with_feature_samples(frequencies, response, *features: Feature) -> tuple[np.ndarray, np.ndarray]:
    """The grid's points together with the complex samples the features hold (refinement points),
    ascending; a sample at a grid frequency replaces the grid's value."""
    points = dict(zip(np.asarray(frequencies, dtype=float).tolist(), np.asarray(response, dtype=complex).tolist()))
    for feature in features:
        points |= {f: complex(v) for f, v in feature.samples}
    f = np.array(sorted(points))
    return f, np.array([points[x] for x in f.tolist()])
