"""The time loop under step-size control (experiment key `tolerance`): every step is taken from
saved FMU states, its embedded error estimate (step_control) weighed against the tolerance, and
a rejected step rolled back (fmi2SetFMUstate, the exchanged values restored) and retried shorter.
Steps land exactly on the record grid t0 + k * interval; rows are taken there only."""

from __future__ import annotations

import math

import numpy as np

from . import stops
from .exchange import Exchange
from .extrapolation import History
from .recorder import Recorder
from .step_control import ErrorNorm, RecordGrid, StepController, step_error


class Steps:
    """What the controller did: accepted and rejected steps, the smallest and largest accepted."""

    def __init__(self):
        self.accepted = self.rejected = 0
        self.smallest, self.largest = math.inf, 0.0

    def accept(self, h: float) -> None:
        self.accepted += 1
        self.smallest, self.largest = min(self.smallest, h), max(self.largest, h)

    def as_dict(self) -> dict:
        return {"accepted": self.accepted, "rejected": self.rejected,
                "smallest": self.smallest if self.accepted else None, "largest": self.largest or None}


def controlled_loop(policy, exchange: Exchange, recorder: Recorder, exp, interval: float, instances: list,
                    history: History, slots: np.ndarray, interrupted: list, steps: Steps, progress=None):
    """Run from exp.start to exp.stop; returns None or the SimulationStopped / EndedBy that ended it.
    `progress(k)` is called with the number of record rows done."""
    values = exchange.array
    if not math.isfinite(values.dot(values)) and (bad := exchange.non_finite()):
        return stops.non_finite(exchange, bad, exp.start)
    recorder.record()
    grid = RecordGrid(exp.start, exp.stop, interval)
    controller = StepController(exp.min_step or exp.step * 1e-4, exp.max_step or interval)
    norm = ErrorNorm(exp.tolerance, len(slots))
    norm.observe(values[slots])
    states, saved = [None] * len(instances), values.copy()
    t, k, wanted = exp.start, 1, min(exp.step, interval)
    try:
        while t < exp.stop:
            h, end, on_grid = grid.clip(t, wanted, k)
            _save(instances, states, values, saved)
            history.push(t, h)
            failure = policy.step(t, h)
            if failure is not None:
                ended = stops.end_requested(failure, exchange, recorder, exp.start, interval)
                return ended or stops.failed(failure, t, h)
            if not math.isfinite(values.dot(values)) and (bad := exchange.non_finite()):
                return stops.non_finite(exchange, bad, end)
            errors, nodes = step_error(history, int(exp.extrapolation), h, slots)
            decision = controller.propose(norm(errors, values[slots]), h, nodes)
            if not decision.accept:
                _restore(instances, states, values, saved)
                steps.rejected += 1
                wanted = decision.h_next
                continue
            steps.accept(h)
            norm.observe(values[slots])
            if on_grid:
                recorder.record() if k <= grid.count else recorder.record_last(end)
                if progress is not None:
                    progress(k)
                k += 1
            # a step shortened to land on the grid says nothing against the step wanted before
            wanted = max(decision.h_next, wanted) if h < wanted else decision.h_next
            t = end
            if interrupted:
                return stops.interrupted(t)
    finally:
        for instance, state in zip(instances, states):
            if state is not None:
                instance.free_state(state)
    return None


def _save(instances: list, states: list, values: np.ndarray, saved: np.ndarray) -> None:
    """The FMU states and exchanged values at the start of a step (state objects reused)."""
    for i, instance in enumerate(instances):
        states[i] = instance.get_state(states[i])
    saved[:] = values


def _restore(instances: list, states: list, values: np.ndarray, saved: np.ndarray) -> None:
    """Roll a rejected step back: every FMU to its state at the step's start, the values too."""
    for instance, state in zip(instances, states):
        instance.set_state(state)
    values[:] = saved
