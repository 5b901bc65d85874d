"""Why a run stopped before its end, as the SimulationStopped it returns with its rows."""

from __future__ import annotations

from ..errors import SimulationStopped
from ..fmi.status import status_name
from .exchange import Exchange
from .policies import Failure


def _stop(message: str, instance: str | None, variable: str | None, time: float, status: str) -> SimulationStopped:
    stop = SimulationStopped(message)
    stop.instance, stop.variable, stop.time, stop.status = instance, variable, time, status
    return stop


def interrupted(t: float) -> SimulationStopped:
    return _stop(f"run interrupted at t = {t:g} s", None, None, t, "interrupted")


def non_finite(exchange: Exchange, bad: str, t: float) -> SimulationStopped:
    instance, _, variable = bad.partition(".")
    return _stop(f"run stopped at t = {t:g} s: {bad} = {exchange.array[exchange.index[bad]]} (non-finite output)",
                 instance, variable, t, "non-finite")


def failed(failure: Failure, t: float, h: float) -> SimulationStopped:
    error = failure.instance.failure(failure.function, failure.status, t)
    message = (f"run stopped at t = {t:g} s: {failure.instance.name}: {failure.function} returned "
               f"{status_name(failure.status)} in the step from t = {t:g} s to {t + h:g} s"
               + (f": {error.detail}" if error.detail else ""))
    return _stop(message, failure.instance.name, None, t, error.status)
