"""The Model Exchange integration of the Model Exchange instances (fmi.me_instance), segment by
segment, on CVode (fmi.me_cvode: the SUNDIALS 7 libraries fmpy ships).

fmpy's `CVodeSolver` integrates from output point to output point and does not set inputs in its
right-hand side; the master needs one segment at a time (from a step's start or an event to the
next event or the step's end), the inputs' polynomial applied at every evaluation and
fmi2CompletedIntegratorStep after every integrator step. So `Cvode` is a small solver of its own
on the same libraries, set up as fmpy's is: BDF, Newton with the dense linear solver, vector
tolerances abstol = reltol * nominals, a maximum step (the instance gives (stop - start) / 50,
fmpy's), root finding on the event indicators. A segment either restarts CVode (CVodeReInit: order 1, a fresh initial
step, the FMU's states and nominals read again) or goes on from where the last one stopped (a new
stop time); the instance decides which (me_instance), so that what a segment computes depends on
what the instance knows, never on calls made before a rollback.
"""


from __future__ import annotations

import ctypes
from collections import deque
from ctypes import c_double
from enum import IntEnum

import numpy as np

from .me_cvode import CV_ROOT_RETURN, CV_SUCCESS, CV_TSTOP_RETURN, FLAG_NAMES, MAX_STEPS, Cvode
from .me_model import InputPolynomials, ModelCalls2
from .status import Status


class Reason(IntEnum):
    """Why a segment ended."""

    REACHED = 0  # its end
    STATE_EVENT = 1  # a root of the event indicators (CVode's root finding)
    STEP_EVENT = 2  # fmi2CompletedIntegratorStep asked for event mode
    TERMINATE = 3  # fmi2CompletedIntegratorStep asked to end the simulation
    FAILED = 4  # an FMI call or CVode failed: see `failure`


class Continuous:
    """The FMU's continuous-time part between two events, integrated segment by segment.

    States are read from the FMU at a segment's restart (after an event or a rollback they may
    have changed), abstol = reltol * nominals read with them (a nominal <= 0 counts as 1). Every
    evaluation sets time, the inputs' polynomial (where one is active) and the states. After every
    integrator step (CV_ONE_STEP) the FMU gets the accepted point and fmi2CompletedIntegratorStep,
    unless it declares it needs none (then CVode runs to the segment's end, CV_NORMAL). An FMU
    without states but with event indicators gets one dummy state (derivative 0), as fmpy gives
    it, so that CVode locates the indicators' roots; one with neither has no solver: a segment
    sets the time and completes one step. `worst` is the worst status <= Warning seen, `failure`
    (function, status) the call that failed."""

    def __init__(self, calls: ModelCalls2, nx: int, nz: int, reltol: float, max_step: float,
                 needs_completed: bool, inputs: InputPolynomials, messages: deque):
        self.calls, self.nx, self.nz, self.reltol = calls, nx, nz, reltol
        self.needs_completed, self.inputs, self.messages = needs_completed, inputs, messages
        self.names = calls.NAMES
        self.worst, self.failure = 0, ("", 0)
        self.resumable = False  # the last segment's end: CVode may go on from it (integrate)
        self.pending_root: float | None = None  # a root CVode found past the last segment's end
        self._z = (c_double * max(1, nz))()
        self.z = np.ctypeslib.as_array(self._z)[:nz]
        n = nx or (1 if nz else 0)
        self.solver = Cvode(n, nz, self._rhs, self._roots, reltol, max_step) if n else None
        self._x = self.solver.x if self.solver is not None else np.zeros(0)
        self._p_x = self._x.ctypes.data
        self._component = calls.component

    def free(self) -> None:
        if self.solver is not None:
            self.solver.free()
            self.solver = None

    # ---- evaluations (CVode's callbacks) and points ---------------------------------------------
    def _at(self, t: float, y: int | None) -> int:
        """The FMU at time t with the inputs at t and the states at address y (None: as they are):
        0, or CVode's code of a failure."""
        calls, component = self.calls, self._component
        if (status := calls.set_time(component, t)) and (code := self._failed("time", status)):
            return code
        if self.inputs.active and (status := self.inputs.apply(t)) and (code := self._failed("real", status)):
            return code
        if y is not None and self.nx and (status := calls.set_states(component, y, self.nx)):
            return self._failed("set_states", status)
        return 0

    def _rhs(self, t: float, y: int, ydot: int) -> int:
        if code := self._at(t, y):
            return code
        if not self.nx:
            c_double.from_address(ydot).value = 0.0
            return 0
        status = self.calls.derivatives(self._component, ydot, self.nx)
        return self._failed("derivatives", status) if status else 0

    def _roots(self, t: float, y: int, gout: int) -> int:
        if code := self._at(t, y):
            return code
        status = self.calls.indicators(self._component, gout, self.nz)
        return self._failed("indicators", status) if status else 0

    def _failed(self, call: str, status: int) -> int:
        """0 for a warning (remembered), else CVode's code: > 0 (retry shorter) for a Discard."""
        if status <= Status.WARNING:
            self.worst = max(self.worst, status)
            return 0
        self.failure = (self.names[call], status)
        return 1 if status == Status.DISCARD else -1

    def set_point(self, t: float, states: bool = True) -> bool:
        """The FMU at time t with the inputs at t (and the solver's states): False on a failure."""
        return not self._at(t, self._p_x if states else None)

    def indicators(self) -> bool:
        """The event indicators now, into `z`: False on a failure."""
        status = self.calls.indicators(self._component, ctypes.addressof(self._z), self.nz) if self.nz else 0
        return not (status and self._failed("indicators", status))

    def integrate(self, t0: float, t1: float, no_set_prior: bool, resume: bool = False,
                  limit: float | None = None) -> tuple[Reason, float]:
        """From t0 (where the FMU is) towards t1: why it stopped, and when (the FMU there). With
        `resume`, CVode goes on from where its last segment left it (its history valid: nothing
        changed since), else it restarts at t0. CVode may step past t1 up to `limit` (the next
        time event, the stop time), as fmpy's does: the FMU gets the states interpolated at t1
        (its steps are the tolerance's, not cut at every communication point). `resumable` then
        says whether the next segment may go on from there (not after a root found past t1)."""
        solver = self.solver
        self.resumable = False
        if solver is None:
            if not self.set_point(t1):
                return Reason.FAILED, t1
            return (self.needs_completed and self._completed(t1, no_set_prior)) or (Reason.REACHED, t1)
        limit = t1 if limit is None or limit < t1 else limit
        if resume:
            if flag := solver.stop_at(limit):
                return self._solver_failed(flag, t0)
        else:
            self.pending_root = None
            if not self._restart(solver, t0, limit):
                return Reason.FAILED, t0
        one_step, steps = self.needs_completed, 0
        while True:
            ahead, t = self._one_step_ahead(solver, t1) if one_step and resume else (None, t1)
            flag, t = (ahead, t) if ahead is not None else solver.advance(t1, one_step)
            if flag < 0:
                return self._solver_failed(flag, t)
            reached = flag == CV_TSTOP_RETURN or (flag == CV_SUCCESS and not one_step)
            if one_step and flag >= CV_SUCCESS and t > t1:  # stepped past t1: the point there
                if failed := solver.interpolate(t1):
                    return self._solver_failed(failed, t1)
                if flag == CV_ROOT_RETURN:  # reported when a segment reaches it, as CV_NORMAL would
                    self.pending_root = t
                reached, flag = True, CV_SUCCESS
            self.resumable = reached
            if reached:
                t = t1
            if not self.set_point(t):
                return Reason.FAILED, t
            reason = Reason.STATE_EVENT if flag == CV_ROOT_RETURN else Reason.REACHED if reached else None
            if self.needs_completed and (outcome := self._completed(t, no_set_prior)):
                return outcome
            if reason is not None:
                return reason, t
            steps += 1
            if steps >= MAX_STEPS:
                solver.message = f"{MAX_STEPS} steps taken before reaching t = {t1!r}"
                return self._solver_failed(-1, t)

    def _one_step_ahead(self, solver: Cvode, t1: float) -> tuple[int | None, float]:
        """Where a resumed one-step segment stands before any new step: at a root found past the
        last segment's end (if it is reached now), at CVode's last step end if that is past t1,
        else nowhere (None: take a step)."""
        if (root := self.pending_root) is not None:
            if root <= t1:
                self.pending_root = None
                flag = solver.interpolate(root)
                return (flag if flag else CV_ROOT_RETURN), root
            return CV_SUCCESS, solver.current_time()
        if (ahead := solver.current_time()) > t1:
            return CV_SUCCESS, ahead
        return None, t1

    def _restart(self, solver: Cvode, t0: float, t1: float) -> bool:
        calls, component, n = self.calls, self._component, self.nx
        if n:
            status = calls.get_states(component, self._p_x, n)
            if status and self._failed("get_states", status):
                return False
            status = calls.nominals(component, solver.abstol.ctypes.data, n)
            if status and self._failed("nominals", status):
                return False
            abstol = solver.abstol
            abstol[abstol <= 0.0] = 1.0
            abstol *= solver.reltol
        flag = solver.restart(t0, t1)
        if flag:
            self._solver_failed(flag, t0)
        return not flag

    def _completed(self, t: float, no_set_prior: bool) -> tuple[Reason, float] | None:
        """fmi2CompletedIntegratorStep at the point t just set: None if the FMU goes on."""
        status, event, terminate = self.calls.completed(no_set_prior)
        if status and self._failed("completed", status):
            return Reason.FAILED, t
        if terminate:
            return Reason.TERMINATE, t
        return (Reason.STEP_EVENT, t) if event else None

    def _solver_failed(self, flag: int, t: float) -> tuple[Reason, float]:
        if self.failure[1] <= Status.WARNING:  # not an FMI call in an evaluation: CVode itself
            said = self.solver.message if self.solver is not None else ""
            self.messages.append((Status.ERROR, f"CVode failed at t = {t!r} s ({FLAG_NAMES.get(flag, flag)})"
                                                + (f": {said}" if said else "")))
            self.failure = ("CVode", Status.ERROR)
        return Reason.FAILED, t
