"""The RIO + lag-filter loop of section 4 designed from a MEASURED torque-to-phi1 response.

Harmonic balance (section 4) in the high-gain limit (kappa -> 0): the loop oscillates where
angle(W P)(jw) = angle R(jw)^-1, with angle R^-1 = angle(1 + j varpi) for g h > 0 and that minus pi
for g h < 0, varpi = (w/w_o - w_o/w)/2. Here P is any response known only on a band, e.g. an
`orchestrator.identify` interpolant of sine-run measurements, in place of the model's P.

The design generalises the paper's choice (negative feedback, f_o = 0.1 Hz, W = sqrt(2)/(1 + s/(7 pi))):
with f_o far below the target, angle R^-1 sits a little below -90 deg and hardly moves with f, so
the first-order lag must supply what P lacks there; T follows in closed form from that phase,
k makes |W| = 1 at the target, g sets the saturated torque, |h| makes tanh saturate (kappa -> 0).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Protocol

import numpy as np
from scipy.optimize import brentq

from antiresonance.paper.harmonic_balance import lag_response, phase_crossings, rio_inverse_phase

HZ = 2 * np.pi
PAPER_MU = 1.2  # synaptic strength, section 4
PAPER_H = 1e3  # |h| of section 4
F_O_RATIO = 1 / 32  # f_o / target: 0.1 Hz for the 3.2 Hz anti-resonance, as in the paper
SATURATION_DEPTH = 100.0  # wanted |h| * (amplitude of y): tanh far in saturation, kappa ~ 0


class MeasuredResponse(Protocol):
    """A torque-to-phi1 response known on a band (e.g. orchestrator.identify.ResponseInterpolant)."""

    @property
    def band(self) -> tuple[float, float]: ...  # Hz

    def at_hz(self, f) -> np.ndarray: ...  # complex P(j 2 pi f), rad/(N*m)


class DesignError(ValueError):
    """No loop of this structure balances at the target; the message says why."""


def _balance_error(response: MeasuredResponse, f_o: float, gh_sign: float, lag) -> Callable[[np.ndarray], np.ndarray]:
    """f -> angle(W P) - angle R^-1, wrapped to (-pi, pi]."""
    def error(f):
        f = np.atleast_1d(np.asarray(f, dtype=float))
        loop = response.at_hz(f) * (1.0 if lag is None else lag_response(f, *lag))
        return np.angle(loop * np.exp(-1j * rio_inverse_phase(f, f_o, gh_sign)))
    return error


def phase_balance_frequencies(response: MeasuredResponse, f_o: float, gh_sign: float,
                              lag: tuple[float, float] | None = None, points: int = 4001) -> np.ndarray:
    """Every frequency (Hz) of the band where angle(W P) = angle R^-1: sign changes of the wrapped
    phase error on a grid (jumps by 2 pi are wrap-arounds, not crossings), polished by brentq."""
    lo, hi = response.band
    f = np.linspace(lo, hi, points)
    error = _balance_error(response, f_o, gh_sign, lag)
    coarse = phase_crossings(f, response.at_hz(f) * (1.0 if lag is None else lag_response(f, *lag)),
                             rio_inverse_phase(f, f_o, gh_sign))
    step = f[1] - f[0]
    polished = []
    for guess in coarse:
        a, b = max(lo, guess - step), min(hi, guess + step)
        ea, eb = error(a)[0], error(b)[0]
        polished.append(brentq(lambda x: error(x)[0], a, b, xtol=1e-12) if ea * eb < 0 else guess)
    return np.array(polished)


def predicted_frequency(response: MeasuredResponse, f_o: float, gh_sign: float,
                        lag: tuple[float, float] | None = None, near: float | None = None) -> float:
    """The closed-loop frequency (Hz) harmonic balance predicts: the crossing nearest `near`
    (default: the lowest); nan if there is none in the band."""
    crossings = phase_balance_frequencies(response, f_o, gh_sign, lag)
    if crossings.size == 0:
        return math.nan
    return float(crossings[np.argmin(np.abs(crossings - near))] if near is not None else crossings[0])


@dataclass(frozen=True)
class RioDesign:
    """RIO (f_o, mu, g, h) and lag filter W = k/(1 + T s) for a loop aimed at target_hz."""

    f_o: float  # Hz
    mu: float
    g: float  # N*m, |u| <= 2 g
    h: float  # 1/rad, negative: negative feedback
    k: float  # W's gain
    T: float  # s, W's time constant
    target_hz: float  # the anti-resonance aimed at
    predicted_hz: float  # harmonic balance on the measured response with these values
    other_crossings_hz: tuple[float, ...]  # where the phases balance too (other possible loops)
    explanation: dict[str, str] = field(default_factory=dict)  # one line per parameter

    @property
    def rio_parameters(self) -> dict[str, float]:
        """For the Rio block."""
        return {"f_o": self.f_o, "mu": self.mu, "g": self.g, "h": self.h}

    @property
    def filter_parameters(self) -> dict[str, float]:
        """For the FirstOrder block."""
        return {"k": self.k, "T": self.T}

    def summary(self) -> str:
        return "\n".join(f"{name} = {getattr(self, name):.4g}: {why}" for name, why in self.explanation.items())


def _lag_for(phase_needed: float, target_hz: float) -> tuple[float, float]:
    """(k, T) of the first-order lag with phase `phase_needed` (rad, in (-pi/2, 0)) and unit gain at target."""
    if not -math.pi / 2 < phase_needed < 0:
        kind = "a phase lead" if phase_needed >= 0 else "more lag than a first-order filter gives"
        raise DesignError(f"balancing at {target_hz:.4g} Hz needs {math.degrees(phase_needed):+.1f} deg from W: "
                          f"{kind} (W = k/(1 + T s) gives between 0 and -90 deg)")
    wT = math.tan(-phase_needed)
    return math.sqrt(1 + wT * wT), wT / (HZ * target_hz)


def design_rio(response: MeasuredResponse, target, *, peak_torque: float = 20e-6, mu: float = PAPER_MU,
               f_o_ratio: float = F_O_RATIO) -> RioDesign:
    """Choose f_o, g, h, k, T so that harmonic balance on the measured `response` lands on `target`
    (Hz, or a Feature such as the first anti-resonance dip found by orchestrator.identify)."""
    f_a = float(getattr(target, "frequency", target))
    lo, hi = response.band
    if not lo < f_a < hi:
        raise DesignError(f"target {f_a:.4g} Hz is outside the measured band [{lo:.4g}, {hi:.4g}] Hz")
    f_o = f_a * f_o_ratio
    p_a = complex(response.at_hz(f_a)[0])
    rio_phase = float(rio_inverse_phase(np.array([f_a]), f_o, -1.0)[0])
    needed = math.remainder(rio_phase - math.atan2(p_a.imag, p_a.real), 2 * math.pi)
    k, T = _lag_for(needed, f_a)
    g = peak_torque / 2
    phi1_amplitude = abs(p_a) * 8 * g / math.pi  # under the square wave's fundamental, |W| = 1
    h = -max(PAPER_H, SATURATION_DEPTH / phi1_amplitude)
    crossings = phase_balance_frequencies(response, f_o, -1.0, (k, T))
    predicted = float(crossings[np.argmin(np.abs(crossings - f_a))]) if crossings.size else math.nan
    explanation = _explain(f_a, f_o, p_a, rio_phase, needed, k, T, g, h, mu, phi1_amplitude)
    others = tuple(float(c) for c in crossings if c != predicted)
    return RioDesign(f_o, mu, g, h, k, T, f_a, predicted, others, explanation)


def _explain(f_a, f_o, p_a, rio_phase, needed, k, T, g, h, mu, phi1_amplitude) -> dict[str, str]:
    deg = math.degrees
    return {
        "f_o": f"f_a/{f_a / f_o:.0f}: far below the target, angle R^-1 = {deg(rio_phase):.1f} deg there and nearly "
               "flat in f, so the balance hardly depends on f_o (the paper's small-f_o regime)",
        "h": f"negative feedback (the paper's sign for entrainment with small f_o); |h| makes |h y| = "
             f"{abs(h) * phi1_amplitude:.0f} >> 1 so tanh saturates (kappa ~ 0, the harmonic balance's limit)",
        "g": f"|u| <= 2g = {2 * g * 1e6:.3g} uN*m; the near-square torque's fundamental is 8g/pi = "
             f"{8 * g / math.pi * 1e6:.3g} uN*m",
        "mu": "the paper's synaptic strength; it enters angle R^-1 only as mu*kappa, ~0 at high gain",
        "T": f"angle P(f_a) = {deg(math.atan2(p_a.imag, p_a.real)):.1f} deg, so W must add {deg(needed):.1f} deg at "
             f"{f_a:.4g} Hz: T = tan({deg(-needed):.1f} deg)/w_a, corner {1 / (HZ * T):.3g} Hz",
        "k": "sqrt(1 + (w_a T)^2): |W(j w_a)| = 1, the loop gain at f_a is that of P alone (the paper's sqrt(2) "
             "for a corner at f_a)",
    }
