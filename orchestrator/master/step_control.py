"""Step-size control of the communication step: the error norm, the controller, and the record
grid the steps land on.

The estimate is step doubling (docs/accuracy.md says why): from the saved FMU states a step of
length h is taken once whole and once as two halves; the difference of every exchanged and
recorded Real value, d = y_halves - y_whole, sees the coupling error and each FMU's own error over
the step alike. The run continues from the halves, whose local error is d / (2**q - 1) for a
local order q (q = p + 1, p the global order of the coupling, see `coupling_order`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np


def coupling_order(extrapolation: int, interpolating: list[bool]) -> int:
    """Global order p of the co-simulation's coupling error: the input polynomial's order + 1,
    at most 2 where an FMU holds its input over the step (the mean of a polynomial, held, weighs a
    varying input correctly to second order only). `interpolating`: canInterpolateInputs of every
    FMU that has connected inputs."""
    order = int(extrapolation) + 1
    return min(order, 2) if extrapolation and not all(interpolating) else order


class ErrorNorm:
    """max_i |e_i| / (rtol * peak_i): relative to the largest magnitude the signal has had (so a
    signal crossing zero does not force tiny steps); a signal that has been 0 at every accepted
    point has no scale yet (its first value would be all error) and is left out until then.
    A non-finite error is an infinite one."""

    def __init__(self, rtol: float, n: int):
        self.rtol = rtol
        self.peak = np.zeros(n)

    def observe(self, values: np.ndarray) -> None:
        np.maximum(self.peak, np.abs(values), out=self.peak)

    def __call__(self, errors: np.ndarray, values: np.ndarray) -> float:
        scale = np.where(self.peak > 0, self.rtol * np.maximum(self.peak, np.abs(values)), 0.0)
        scaled = np.divide(np.abs(errors), scale, out=np.zeros_like(scale), where=scale > 0)
        error = float(scaled.max()) if scaled.size else 0.0
        return error if math.isfinite(error) and np.isfinite(errors).all() else math.inf


@dataclass(frozen=True)
class Decision:
    accept: bool
    h_next: float


class StepController:
    """Local error C * h**q: the next step is h * (safety / error)**(1/q), within growth and
    shrink factors and the step bounds. A step at min_step is accepted whatever its error, and so
    is one the record grid stretched to its time from there (up to STRETCH times min_step): rejected,
    it would be proposed at min_step and stretched again, forever."""

    def __init__(self, order: int, min_step: float, max_step: float, safety: float = 0.8, growth: float = 2.0,
                 shrink: float = 0.2):
        self.order, self.min_step, self.max_step = order, min_step, max_step
        self.safety, self.growth, self.shrink = safety, growth, shrink

    def propose(self, error: float, h: float) -> Decision:
        if error > 1.0 and h > self.min_step * STRETCH * (1 + 1e-12):
            return Decision(False, self._limit(min(self._solve(error, h), h * self.safety), h))
        return Decision(True, self._limit(self._solve(error, h), h))

    def _solve(self, error: float, h: float) -> float:
        if error <= 0.0:
            return h * self.growth
        if not math.isfinite(error):
            return h * self.shrink
        return h * (self.safety / error) ** (1.0 / self.order)

    def _limit(self, h_next: float, h: float) -> float:
        h_next = min(max(h_next, h * self.shrink), h * self.growth)
        return min(max(h_next, self.min_step), self.max_step)


STRETCH = 1.05  # RecordGrid.clip lands a step on a record time it falls short of by at most 5 %


class RecordGrid:
    """Record times t0 + k * interval (computed, never accumulated) up to stop. `clip` shortens a
    step so that none passes the next record time: one that reaches it (or falls short by at most
    5 %) lands on it exactly; one that would leave a sliver before it is halved."""

    def __init__(self, t0: float, stop: float, interval: float):
        self.t0, self.stop, self.interval = t0, stop, interval
        self.count = math.floor((stop - t0) / interval * (1 + 1e-12) + 1e-9)

    def time(self, k: int) -> float:
        if k > self.count:
            return self.stop
        time = self.t0 + k * self.interval
        return self.stop if k == self.count and abs(time - self.stop) <= 1e-9 * self.interval else time

    def clip(self, t: float, h: float, k: int) -> tuple[float, float, bool]:
        """(step, end, whether the end is record time k) for a step h wanted at t < time(k)."""
        target = self.time(k)
        remaining = target - t
        if h * STRETCH >= remaining:
            return remaining, target, True
        if 2 * h > remaining:
            h = remaining / 2
        return h, t + h, False
