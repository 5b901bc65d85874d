"""The time loop under step-size control (experiment key `tolerance`): every step is taken from
saved FMU states twice, whole and as two halves (step doubling, see step_control); the run goes
on from the halves when their difference meets the tolerance, else everything is rolled back
(fmi2SetFMUstate, the exchanged values and their history restored) and retried shorter. Steps
land exactly on the record grid t0 + k * interval; rows are taken there only.

`replay_loop` runs a given sequence of steps without control: the companion run on the whole
steps, whose rows against the run's give its Richardson error estimate (master.richardson)."""

from __future__ import annotations

import math

import numpy as np

from . import stops
from .exchange import Exchange
from .extrapolation import History
from .recorder import Recorder
from .step_control import ErrorNorm, RecordGrid, StepController


class Steps:
    """What the controller did: accepted and rejected steps, the smallest and largest accepted,
    and the accepted ones as (t, h, whether t + h is a record time) for a replay."""

    def __init__(self):
        self.accepted = self.rejected = 0
        self.smallest, self.largest = math.inf, 0.0
        self.sequence: list[tuple[float, float, bool]] = []

    def accept(self, t: float, h: float, on_grid: bool) -> None:
        self.accepted += 1
        self.smallest, self.largest = min(self.smallest, h), max(self.largest, h)
        self.sequence.append((t, h, on_grid))

    def as_dict(self) -> dict:
        return {"accepted": self.accepted, "rejected": self.rejected,
                "smallest": self.smallest if self.accepted else None, "largest": self.largest or None}


class Saved:
    """The FMU states, exchanged values and extrapolation history at the start of a step (the
    state objects reused); `restore` rolls a step, or a part of one, back to them."""

    def __init__(self, instances: list, values: np.ndarray, history: History):
        self.instances, self.values, self.history = instances, values, history
        self.states, self.copy = [None] * len(instances), values.copy()
        self.past = history.saved()

    def save(self) -> None:
        for i, instance in enumerate(self.instances):
            self.states[i] = instance.get_state(self.states[i])
        self.copy[:] = self.values
        self.past = self.history.saved()

    def restore(self) -> None:
        for instance, state in zip(self.instances, self.states):
            instance.set_state(state)
        self.values[:] = self.copy
        self.history.restore(self.past)

    def free(self) -> None:
        for instance, state in zip(self.instances, self.states):
            if state is not None:
                instance.free_state(state)


def _doubled(policy, saved: Saved, history: History, t: float, h: float):
    """The step t -> t + h whole, then (from the saved states) as two halves: (failure or None,
    y_halves - y_whole over every exchanged and recorded Real value)."""
    values = saved.values
    history.push(t, h)
    if (failure := policy.step(t, h)) is not None:
        return failure, None
    whole = values.copy()
    saved.restore()
    for start in (t, t + h / 2):
        history.push(start, h / 2)
        if (failure := policy.step(start, h / 2)) is not None:
            return failure, None
    return None, values - whole


def controlled_loop(policy, exchange: Exchange, recorder: Recorder, exp, interval: float, instances: list,
                    history: History, order: int, interrupted: list, steps: Steps, progress=None):
    """Run from exp.start to exp.stop; returns None or the SimulationStopped / EndedBy that ended it.
    `order` is the coupling's global order p; `progress(k)` is called with the record rows done."""
    values = exchange.array
    if not math.isfinite(values.dot(values)) and (bad := exchange.non_finite()):
        return stops.non_finite(exchange, bad, exp.start)
    recorder.record()
    grid = RecordGrid(exp.start, exp.stop, interval)
    controller = StepController(order + 1, exp.min_step or exp.step * 1e-4, exp.max_step or interval)
    norm, halves = ErrorNorm(exp.tolerance, len(values)), 2.0 ** (order + 1) - 1  # local error = d / halves
    norm.observe(values)
    saved = Saved(instances, values, history)
    t, k, wanted = exp.start, 1, min(exp.step, interval)
    try:
        while t < exp.stop:
            h, end, on_grid = grid.clip(t, wanted, k)
            saved.save()
            failure, difference = _doubled(policy, saved, history, t, h)
            if failure is not None:
                ended = stops.end_requested(failure, exchange, recorder, exp.start, interval)
                return ended or stops.failed(failure, t, h)
            decision = controller.propose(norm(difference / halves, values), h)
            if not decision.accept:
                saved.restore()
                steps.rejected += 1
                wanted = decision.h_next
                if interrupted:  # a run that rejects step after step still stops when told to
                    return stops.interrupted(t)
                continue
            if not math.isfinite(values.dot(values)) and (bad := exchange.non_finite()):
                return stops.non_finite(exchange, bad, end)
            steps.accept(t, h, on_grid)
            norm.observe(values)
            if on_grid:
                _record(recorder, grid, k, end, progress)
                k += 1
            # a step shortened to land on the grid says nothing against the step wanted before
            wanted = max(decision.h_next, wanted) if h < wanted else decision.h_next
            t = end
            if interrupted:
                return stops.interrupted(t)
    finally:
        saved.free()
    return None


def _record(recorder: Recorder, grid: RecordGrid, k: int, end: float, progress) -> None:
    recorder.record() if k <= grid.count else recorder.record_last(end)
    if progress is not None:
        progress(k)


def replay_loop(policy, exchange: Exchange, recorder: Recorder, grid: RecordGrid, sequence, interrupted: list):
    """The steps (t, h, on_grid) of `sequence`, each taken once, rows where they land on the grid."""
    recorder.record()
    k = 1
    for t, h, on_grid in sequence:
        if (failure := policy.step(t, h)) is not None:
            return stops.failed(failure, t, h)
        if on_grid:
            _record(recorder, grid, k, t + h, None)
            k += 1
        if interrupted:
            return stops.interrupted(t + h)
    return None
