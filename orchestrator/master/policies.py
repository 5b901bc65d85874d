"""Stepping policies: in which order instances are fed, stepped and read in one macro step.

A stage is (instance, feed or None, do_step, read or None); each call returns an FMI status, and
anything worse than Warning ends the step with a Failure naming the call.
"""

from __future__ import annotations

from dataclasses import dataclass

from ..fmi import FmuInstance, Status

_LAST_GOOD = Status.WARNING


@dataclass
class Failure:
    instance: FmuInstance
    function: str
    status: int


class GaussSeidel:
    """Each instance is fed the newest outputs, stepped and read, in dependency order."""

    def __init__(self, stages):
        self.stages = stages

    def step(self, t: float, h: float) -> Failure | None:
        for instance, feed, do_step, read in self.stages:
            if feed is not None and (status := feed()) > _LAST_GOOD:
                return Failure(instance, _function(feed, "fmi2SetReal"), status)
            if (status := do_step(t, h, 1)) > _LAST_GOOD:
                return Failure(instance, "fmi2DoStep", status)
            if read is not None and (status := read()) > _LAST_GOOD:
                return Failure(instance, _function(read, "fmi2GetReal"), status)
        return None


class Jacobi(GaussSeidel):
    """Every instance is fed the outputs at t, then all are stepped, then all are read."""

    def step(self, t: float, h: float) -> Failure | None:
        for instance, feed, _, _ in self.stages:
            if feed is not None and (status := feed()) > _LAST_GOOD:
                return Failure(instance, _function(feed, "fmi2SetReal"), status)
        for instance, _, do_step, _ in self.stages:
            if (status := do_step(t, h, 1)) > _LAST_GOOD:
                return Failure(instance, "fmi2DoStep", status)
        for instance, _, _, read in self.stages:
            if read is not None and (status := read()) > _LAST_GOOD:
                return Failure(instance, _function(read, "fmi2GetReal"), status)
        return None


def _function(call, default: str) -> str:
    """The FMI function a failed call made (a call of several kinds says which)."""
    return getattr(call, "function", default)


POLICIES = {"gauss-seidel": GaussSeidel, "jacobi": Jacobi}
