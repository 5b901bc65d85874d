"""Step-size control of the communication step: the embedded error estimate, the error norm, the
controller, and the record grid the steps land on.

The estimate: an input extrapolated with order p from samples at local times s_j <= 0 misses its
source's output by e(tau) ~ y^(p+1)/(p+1)! * w(tau), w(tau) = prod_j (tau - s_j). After the step
the source's value at t+h is known, so the defect d = y(t+h) - P_p(t+h) = y^(p+1)/(p+1)! * w(h)
comes for free. A consumer integrates the mean of e over the step, kappa * d with kappa =
mean(w) / w(h) (1/2, 5/12, 3/8 for equal steps and p = 0, 1, 2): the signal's communication error
of the step, in its own units, which the norm weighs against the tolerance.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .extrapolation import History, taylor_coefficients


def _node_polynomial(nodes) -> np.ndarray:
    """Ascending coefficients of prod_j (tau - nodes_j)."""
    coefficients = np.array([1.0])
    for node in nodes:
        coefficients = np.append(0.0, coefficients) - node * np.append(coefficients, 0.0)
    return coefficients


def _mean_coefficients(nodes) -> list[float]:
    """b_k with mean over [0, h] of w = sum_k b_k h**k (a posynomial: every node is <= 0)."""
    return [float(a) / (k + 1) for k, a in enumerate(_node_polynomial(nodes))]


def _posynomial(coefficients: list[float], h: float) -> tuple[float, float]:
    """Value and log-log slope of sum_k b_k h**k at h > 0."""
    value = slope = 0.0
    for k, b in enumerate(coefficients):
        term = b * h**k
        value, slope = value + term, slope + k * term
    return value, slope / value


def step_error(history: History, order: int, h: float, slots: np.ndarray) -> tuple[np.ndarray, list[float]]:
    """kappa * defect of the exchanged values `slots` over the step just taken from the history's
    newest time (the new values are in history.array), and the sample nodes it used."""
    used = min(order, len(history.times) - 1)
    nodes = history.local_times(used + 1)
    values = np.array(list(history.samples)[len(history.samples) - used - 1:])[:, slots]
    coefficients = taylor_coefficients(nodes, values)
    predicted = (h ** np.arange(used + 1)) @ coefficients
    mean, _ = _posynomial(_mean_coefficients(nodes), h)
    kappa = mean / float(np.polyval(_node_polynomial(nodes)[::-1], h))
    return kappa * (history.array[slots] - predicted), list(nodes)


class ErrorNorm:
    """max_i |e_i| / (rtol * peak_i): relative to the largest magnitude the signal has had (so a
    signal crossing zero does not force tiny steps); a signal that has been 0 at every accepted
    point has no scale yet (its first value would be all error) and is left out until then."""

    def __init__(self, rtol: float, n: int):
        self.rtol = rtol
        self.peak = np.zeros(n)

    def observe(self, values: np.ndarray) -> None:
        np.maximum(self.peak, np.abs(values), out=self.peak)

    def __call__(self, errors: np.ndarray, values: np.ndarray) -> float:
        scale = np.where(self.peak > 0, self.rtol * np.maximum(self.peak, np.abs(values)), 0.0)
        scaled = np.divide(np.abs(errors), scale, out=np.zeros_like(scale), where=scale > 0)
        return float(scaled.max()) if scaled.size else 0.0


@dataclass(frozen=True)
class Decision:
    accept: bool
    h_next: float


class StepController:
    """The error of a step of length h is C * mean_w(h), mean_w a posynomial fixed by the sample
    nodes: the next step solves C * mean_w(h_next) = safety (rather than assuming h**(p+1), which
    is wrong right after a rejection, when the samples stay where they were)."""

    def __init__(self, min_step: float, max_step: float, safety: float = 0.8, growth: float = 2.0,
                 shrink: float = 0.2):
        self.min_step, self.max_step = min_step, max_step
        self.safety, self.growth, self.shrink = safety, growth, shrink

    def propose(self, error: float, h: float, nodes: list[float]) -> Decision:
        if error > 1.0 and h > self.min_step * (1 + 1e-12):
            return Decision(False, self._limit(min(self._solve(error, h, nodes), h * self.safety), h))
        return Decision(True, self._limit(self._solve(error, h, nodes), h))  # at min_step: accepted anyway

    def _solve(self, error: float, h: float, nodes: list[float]) -> float:
        if error <= 0.0 or not math.isfinite(error):
            return h * (self.growth if error <= 0.0 else self.shrink)
        coefficients = _mean_coefficients(nodes)
        used, _ = _posynomial(coefficients, h)
        target = math.log(self.safety * used / error)
        x = math.log(h)
        for _ in range(30):  # convex in log-log: Newton converges
            value, slope = _posynomial(coefficients, math.exp(x))
            step = (math.log(value) - target) / slope
            x -= step
            if abs(step) < 1e-10:
                break
        return math.exp(x)

    def _limit(self, h_next: float, h: float) -> float:
        h_next = min(max(h_next, h * self.shrink), h * self.growth)
        return min(max(h_next, self.min_step), self.max_step)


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
        if h * 1.05 >= remaining:
            return remaining, target, True
        if 2 * h > remaining:
            h = remaining / 2
        return h, t + h, False
