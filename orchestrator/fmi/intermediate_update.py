"""FMI 3.0 intermediate update of inputs (providesIntermediateUpdate).

An FMU whose inputs are all scalar Float64 `intermediateUpdate` variables calls the master back
inside fmi3DoStep; at each call that requests it (intermediateVariableSetRequested), the master
sets those inputs to their value at the call's time: the polynomial the input extrapolation gives
for the step, its value at the step's start (the feed's fmi3SetFloat64) and its derivatives (the
feed's derivative writes, orders 1 and 2). This is FMI 2's canInterpolateInputs, so the model says
`can_interpolate_inputs` for such an FMU (model_description3), and an FMU that steps internally
sees the extrapolated input rather than its value held. A callback cannot fail a step: the worst
status of its fmi3SetFloat64 calls is kept, and the stepper returns it after the step.
"""

from __future__ import annotations

import ctypes
from collections.abc import Callable
from typing import Any

from fmpy.fmi3 import fmi3IntermediateUpdateCallback

from ..model.fmu import ModelInfo


def intermediate_inputs(model: ModelInfo) -> list[str]:
    """The inputs an intermediate update sets: all of the FMU's inputs, where it provides
    intermediate update and every input is a scalar Float64 intermediateUpdate variable; else []."""
    inputs = [v for v in model.variables.values() if v.causality == "input"]
    if not (model.provides_intermediate_update and inputs):
        return []
    if all(v.type == "Float64" and not v.shape and v.intermediate_update for v in inputs):
        return [v.name for v in inputs]
    return []


class IntermediateInputs:
    """The callback of one instance, and the input polynomial of the step being taken."""

    def __init__(self, names: list[str], references: Any, set_float64: Callable[..., int]):
        self.names, self.count = names, len(names)
        self.references, self.set_float64 = references, set_float64
        self.component: int | None = None
        self.values: Any = None  # the ctypes buffer of the inputs at the step's start (the feed's)
        self.rates: dict[int, Any] = {}  # derivative order -> the ctypes buffer of those derivatives
        self.start = 0.0  # the step's start time
        self.worst = 0  # the worst status of this step's fmi3SetFloat64 calls
        self._scratch = (ctypes.c_double * self.count)()
        self.callback = fmi3IntermediateUpdateCallback(self._update)

    def follow(self, names: list[str], references: Any, buffer: Any) -> None:
        """The feed's buffer of the inputs at the step's start, in the feed's order of them."""
        self.names, self.references, self.values = list(names), references, buffer

    def begin_step(self, t: float) -> None:
        self.start, self.worst = t, 0

    def rate_writer(self, order: int, buffer: Any) -> Callable[[], int]:
        """What the feed calls after it wrote `buffer` (the order-th derivatives): nothing to send,
        the callback reads the buffer during the step."""
        self.rates[order] = buffer
        return lambda: 0

    def _update(self, _environment, time: float, set_requested: bool, _get_allowed: bool, _finished: bool,
                _can_return_early: bool, early_return_requested, _early_return_time) -> None:
        if early_return_requested:
            early_return_requested[0] = False
        if not set_requested or self.values is None or self.component is None:
            return
        tau = time - self.start
        first, second, values, out = self.rates.get(1), self.rates.get(2), self.values, self._scratch
        for i in range(self.count):
            value = values[i]
            if first is not None:
                value += first[i] * tau
            if second is not None:
                value += 0.5 * second[i] * tau * tau
            out[i] = value
        status = self.set_float64(self.component, self.references, self.count, out, self.count)
        self.worst = max(self.worst, status)
