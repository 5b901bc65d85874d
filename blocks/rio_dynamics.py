"""The reciprocal inhibition oscillator (RIO) of section 4, as plain Python.

q = f(s)(M tanh(q) + H y), u = G tanh(q), f(s) = 2 w_o s/(s + w_o)^2, M = -mu [[0,1],[1,0]],
H = h (1, -1)^T, G = g (1, -1). Each component of f(s) is realised as the two-state system
    p' = w_o q,   q' = -w_o p - 2 w_o q + 2 w_o w,
so the oscillator has the four states (p1, q1, p2, q2). Scalar code: faster than numpy for 4 states.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

# The paper's f_o reach 20 Hz. The substep shrinks as 1/f_o, so the cost of a step grows with it:
# at 1 kHz a 1 ms step takes 63 substeps, at 1e300 Hz it would never end.
MAX_F_O = 1000.0  # Hz


@dataclass(frozen=True)
class RioParameters:
    f_o: float = 12.0  # Hz, intrinsic frequency (w_o = 2 pi f_o)
    mu: float = 1.2  # synaptic strength
    g: float = 1e-5  # N*m, output gain: |u| <= 2 g
    h: float = 1e3  # 1/rad, sensory feedback gain (sign: positive or negative feedback)
    q1_start: float = 0.1
    q2_start: float = -0.1

    def problems(self) -> list[str]:
        found = [f"{name} must be finite, got {value!r}" for name, value in vars(self).items()
                 if not math.isfinite(value)]
        if math.isfinite(self.f_o) and self.f_o <= 0:
            found.append(f"f_o must be > 0 Hz, got {self.f_o!r}")
        elif math.isfinite(self.f_o) and self.f_o > MAX_F_O:
            found.append(f"f_o must be <= {MAX_F_O:g} Hz, got {self.f_o!r}: the RK4 substep is 0.1/w_o, so each "
                         f"step would take {self.substeps(1e-3):.3g} substeps per ms")
        if math.isfinite(self.mu) and self.mu < 0:
            found.append(f"mu must be >= 0, got {self.mu!r}")
        return found

    def substeps(self, h: float) -> int:
        """RK4 substeps over a step h: substeps <= min(2 ms, 0.1/w_o) (with y held the oscillator is
        linear but for mu tanh(q); RK4's error there ~1e-7 of its states after 5 s at 2 Hz)."""
        return max(1, math.ceil(h / min(2e-3, 0.1 / self.omega_o) - 1e-9))

    @property
    def omega_o(self) -> float:
        return 2 * math.pi * self.f_o

    def initial_state(self) -> tuple[float, float, float, float]:
        return (0.0, self.q1_start, 0.0, self.q2_start)


def rio_rhs(state, y: float, p: RioParameters):
    """d/dt (p1, q1, p2, q2) for sensory input y."""
    p1, q1, p2, q2 = state
    w_o = p.omega_o
    w1 = -p.mu * math.tanh(q2) + p.h * y
    w2 = -p.mu * math.tanh(q1) - p.h * y
    return (w_o * q1, w_o * (2 * w1 - p1 - 2 * q1), w_o * q2, w_o * (2 * w2 - p2 - 2 * q2))


def rio_output(state, p: RioParameters) -> float:
    """Torque u = G tanh(q) (N*m)."""
    return p.g * (math.tanh(state[1]) - math.tanh(state[3]))


def rio_advance(state, y: float, h: float, p: RioParameters):
    """RK4 over one communication step h with y held; substeps <= min(2 ms, 0.1/w_o).
    This is the Rio FMU's hot path, so the four stages of `rio_rhs` are written out on floats, with
    the parameters read once per step: the same operations in the same order (the result is that of
    RK4 on `rio_rhs` to the bit), at half the cost of calling it."""
    steps = p.substeps(h)
    dt = h / steps
    half, sixth = 0.5 * dt, dt / 6.0
    w_o, neg_mu, hy = p.omega_o, -p.mu, p.h * y
    tanh = math.tanh
    x1, x2, x3, x4 = state
    for _ in range(steps):
        a1, a3 = w_o * x2, w_o * x4
        a2 = w_o * (2 * (neg_mu * tanh(x4) + hy) - x1 - 2 * x2)
        a4 = w_o * (2 * (neg_mu * tanh(x2) - hy) - x3 - 2 * x4)
        s1, s2, s3, s4 = x1 + half * a1, x2 + half * a2, x3 + half * a3, x4 + half * a4
        b1, b3 = w_o * s2, w_o * s4
        b2 = w_o * (2 * (neg_mu * tanh(s4) + hy) - s1 - 2 * s2)
        b4 = w_o * (2 * (neg_mu * tanh(s2) - hy) - s3 - 2 * s4)
        s1, s2, s3, s4 = x1 + half * b1, x2 + half * b2, x3 + half * b3, x4 + half * b4
        c1, c3 = w_o * s2, w_o * s4
        c2 = w_o * (2 * (neg_mu * tanh(s4) + hy) - s1 - 2 * s2)
        c4 = w_o * (2 * (neg_mu * tanh(s2) - hy) - s3 - 2 * s4)
        s1, s2, s3, s4 = x1 + dt * c1, x2 + dt * c2, x3 + dt * c3, x4 + dt * c4
        d1, d3 = w_o * s2, w_o * s4
        d2 = w_o * (2 * (neg_mu * tanh(s4) + hy) - s1 - 2 * s2)
        d4 = w_o * (2 * (neg_mu * tanh(s2) - hy) - s3 - 2 * s4)
        x1 += sixth * (a1 + 2.0 * (b1 + c1) + d1)
        x2 += sixth * (a2 + 2.0 * (b2 + c2) + d2)
        x3 += sixth * (a3 + 2.0 * (b3 + c3) + d3)
        x4 += sixth * (a4 + 2.0 * (b4 + c4) + d4)
    return (x1, x2, x3, x4)
