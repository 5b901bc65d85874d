"""Model Exchange FMUs as components: the master integrates them behind the instance protocol
(fmi.protocol), so that held and extrapolated feeds, step-size control with rollback, sweeps with
reuse, branching and the recorder run them as they run Co-Simulation FMUs.

`Me2Instance` (FMI 2.0) and `Me3Instance` (FMI 3.0) are their Co-Simulation twins (FmuInstance,
Fmi3Instance: loading, values, FMU states, failures, release) with `ModelExchange`'s step: CVode
(fmi.me_integrator) integrates [t, t+h], and the FMU is left at t+h in continuous-time mode with
its states set, where the master's readers read it. As FMI 2.0 (3.2.4) and 3.0 (3.3) lay it out:

- Tolerance: the model's setup_tolerance (the component's, else the DefaultExperiment's), else
  1e-5, as fmpy.simulate_fmu integrates; it also goes to fmi2SetupExperiment /
  fmi3EnterInitializationMode. abstol = reltol * nominals; the largest integrator step is
  (stop - start) / 50, fmpy simulateME's, so that results agree with it.
- CVode may step past a communication point (never past the next time event or the stop time)
  and gives the FMU the states there interpolated, as fmpy's CVode does: its steps are its
  tolerance's, not cut at every point, and the runs agree with fmpy's to a tolerance (a root it
  finds past the point is reported when a segment reaches it; step events are then taken at the
  points, as fmpy takes them).
- CVode goes on across a communication point where nothing changed (the continuous inputs written
  equal the last, none varies over the step, no event, no FMU state taken or set since): a
  restart costs its history, about a tolerance of error each (20 s of VanDerPol in 0.01 s steps:
  2e-2 off instead of 3e-6). It restarts (states, nominals read again) where an input jumps or
  varies, after every event, and after an FMU state is taken or set: a step and its retry after
  set_state both start afresh, bit for bit the same.
- A held input that jumps is an event where an event indicator's sign flips against the last
  step's end. Discrete inputs (variability not continuous), which FMI forbids to set in
  continuous-time mode, are set in an event where they changed, as are parameters during a run.
- Interpolated inputs: after the value's writer the master writes derivatives (orders 1, 2); for
  the next step only, every evaluation sets u(t) = u0 + u1 (t - t0) + u2 (t - t0)^2 / 2 of the
  continuous ones (me_model.InputPolynomials); held inputs cost nothing.
- Time events: integrated up to nextEventTime exactly and handled there (at the step's end if it
  falls on it: the outputs at t+h are the event's); one within 16 ulps of a point is taken there.
- State events: CVode's root finding on the event indicators locates the crossing.
- Step events: fmi2CompletedIntegratorStep after every integrator step (CVode in CV_ONE_STEP
  mode), as the standard asks, not once per output point as fmpy calls it; none for an FMU with
  completedIntegratorStepNotNeeded.
- Every event: the event iteration (fmi2NewDiscreteStates / fmi3UpdateDiscreteStates until no
  new discrete states are needed), then continuous-time mode; after exit_initialization_mode too.
- terminateSimulation returns Discard with the FMU at that time; `terminated_at()` gives it.
- Failures: the failed FMI call, or CVode (Error, its message among the instance's messages),
  returns its status and is named by `step_function`.
- FMU states hold the continuous states and time; what the instance knows besides (me_model.Book:
  next time event, indicators, discrete inputs set last, mode) is kept per state object and
  appended to serialized states.
"""

from __future__ import annotations

import ctypes
import os
import sys
from collections.abc import Callable
from typing import Any, ClassVar

import numpy as np
from fmpy.fmi2 import FMU2Model
from fmpy.fmi3 import FMU3Model

from ..errors import FmiError
from ..model.fmu import ModelInfo
from .fmi3_instance import Fmi3Instance
from .fmpy_bridge import loaded_functions
from .instance import FmuInstance, needed_member
from .lifecycle import InstanceLifecycle
from .log_routing import arm_log_proxy
from .log_routing3 import LOG_MESSAGE
from .me_integrator import Continuous, Reason
from .me_model import Book, InputPolynomials, KeptStates, ModelCalls2, ModelCalls3, watched_writer
from .model_description3 import refuse_unsupported
from .protocol import Instance
from .status import Status

DEFAULT_TOLERANCE = 1e-5  # fmpy simulate_fmu's relative tolerance where the DefaultExperiment gives none
MAX_STEP_PARTS = 50  # the largest integrator step is (stop - start) / 50, as fmpy's simulateME sets it
_ULPS = 16 * sys.float_info.epsilon  # an event this close (relative) to a point is taken there


def new_model_exchange_instance(name: str, model: ModelInfo) -> Instance:
    """The Model Exchange instance of the model's FMI version (`model` is as_model_exchange())."""
    return Me3Instance(name, model) if model.fmi3 else Me2Instance(name, model)


def _near(t: float) -> float:
    return _ULPS * max(1.0, abs(t))


class ModelExchange(KeptStates, InstanceLifecycle):
    """The Model Exchange step and bookkeeping on a Co-Simulation twin class (TWIN), whose calls it
    extends (its FMU states: me_model.KeptStates): MODEL_CLASS is fmpy's class it loads, CALLS
    binds the version's Model Exchange calls, GET_STATE names its fmiXGetFMUstate."""

    MODEL_CLASS: ClassVar[type]
    GET_STATE: ClassVar[str]
    step_function: str

    def __init__(self, name: str, model: ModelInfo):
        super().__init__(name, model)
        self.step_function = "CVode"
        self._calls: ModelCalls2 | None = None
        self._inputs: InputPolynomials | None = None
        self._continuous: Continuous | None = None
        self._reltol, self._max_step, self._stop = DEFAULT_TOLERANCE, float("inf"), float("inf")
        self._book = Book()
        self._kept: dict[int, Book] = {}  # FMU state object -> what the instance knew then

    # ---- life cycle ---------------------------------------------------------------------------
    def open(self, start: float, stop: float, keep_initial_state: bool = False) -> None:
        """As the twin's open, with fmpy's Model Exchange class and instantiation."""
        if self.model.fmi3:
            refuse_unsupported(self.model)
        self.time = start
        slave = self._unzip_and_load(self.MODEL_CLASS, None if self.model.fmi3 else needed_member)
        self._raw = loaded_functions(slave, self.CALLS.FUNCTIONS, self.MODEL_CLASS.__name__)
        self._instantiate_me(slave)
        if keep_initial_state and self.model.can_get_set_state:
            self._initial_state = ctypes.c_void_p()
            if self._raw[self.GET_STATE](slave.component, ctypes.byref(self._initial_state)) > Status.WARNING:
                self._initial_state = None  # no fallback for the reset then; not an error of this run
        self._calls = self.CALLS(slave.dll, slave.component)
        self._experiment_of_run(start, stop, self.model.setup_tolerance)
        self._set_up(start, stop, self.model.setup_tolerance)

    def _instantiate_me(self, slave: Any) -> None:
        raise NotImplementedError

    def _experiment_of_run(self, start: float, stop: float, tolerance: float | None) -> None:
        raise NotImplementedError

    def _set_up(self, start: float, stop: float, tolerance: float | None) -> None:
        """A run: its solver (made at exit_initialization_mode) with its tolerance and largest step,
        nothing known yet."""
        self._free_solver()
        self._reltol = DEFAULT_TOLERANCE if tolerance is None else tolerance
        self._max_step = (stop - start) / MAX_STEP_PARTS if stop > start else float("inf")
        self._stop = stop
        assert self._calls is not None
        self._inputs = InputPolynomials(self._calls)
        self._kept.clear()
        self._book.restore(Book(start))

    def restart(self, start: float, stop: float, tolerance: float | None) -> bool:
        """The twin's reset (fmi2Reset / fmi3Reset, else the initial state), then a new solver."""
        if not self.TWIN.restart(self, start, stop, tolerance):
            return False
        self._set_up(start, stop, tolerance)
        return True

    def finish_run(self) -> None:
        self._book.continuous = False
        self.TWIN.finish_run(self)

    def close(self) -> None:
        self._free_solver()
        super().close()

    def _free_solver(self) -> None:
        continuous, self._continuous = self._continuous, None
        if continuous is not None:
            continuous.free()

    def exit_initialization_mode(self) -> None:
        """The twin's exit, then the initial event iteration and continuous-time mode."""
        self.TWIN.exit_initialization_mode(self)
        me, calls, inputs, book = self.model.me, self._calls, self._inputs, self._book
        assert me is not None and calls is not None and inputs is not None
        if self._continuous is None:
            self._continuous = Continuous(calls, me.continuous_states, me.event_indicators, self._reltol,
                                          self._max_step, me.needs_completed_integrator_step, inputs, self.messages)
        continuous, book.now = self._continuous, self.time or 0.0
        status, function, ended = self._iterate(enter=False)
        self._check(function, status)
        if ended:
            raise FmiError(function, "terminateSimulation", self.name, self.time,
                           "the FMU ended the simulation during initialization")
        if not continuous.indicators():
            raise self.failure(*continuous.failure, self.time)
        book.indicators, book.continuous = tuple(continuous.z), True

    def terminated_at(self) -> float | None:
        return self._book.ended_at

    # ---- values -------------------------------------------------------------------------------
    def set_values(self, values: dict[str, Any]) -> None:
        """The twin's set_values; during a run (a branch's values) in an event at the current time."""
        if not values:
            return
        self._book.discrete.clear()  # inputs among the values: what discrete writers set last is unknown
        if not self._book.continuous:
            self.TWIN.set_values(self, values)
            return
        self._check(self.CALLS.NAMES["update"], self._in_event(lambda: self.TWIN.set_values(self, values) or 0))

    def writer(self, kind: str, names: list[str], buffer) -> Any:  # a call () -> status (the twin's: a partial)
        """The twin's writer, watched (me_model.watched_writer)."""
        variables = [self.model.variables[n] for n in names]
        if kind == "Real" and all(v.count == 1 for v in variables):
            assert self._inputs is not None
            self._inputs.values[tuple(names)] = buffer  # u0 of an interpolated input
        key = None if all(v.variability == "continuous" for v in variables) else "\x1f".join((kind, *names))
        return watched_writer(kind, buffer, self.TWIN.writer(self, kind, names, buffer), key, self._book,
                              self._in_event)

    def derivative_writer(self, names: list[str], order: int, buffer) -> Any:  # a call () -> status
        """A call () -> status that takes the `order`-th derivatives of the Real inputs `names`
        (after their writer) for the next step (me_model.InputPolynomials)."""
        variables = [self.model.variables[n] for n in names]
        assert self._inputs is not None
        return self._inputs.derivative_writer(names, order, buffer, [v.value_reference for v in variables],
                                              [v.variability == "continuous" for v in variables])

    def _in_event(self, action: Callable[[], int]) -> int:
        """`action` (setting values) in an event at the current time: the worst status."""
        calls, book, continuous = self._calls, self._book, self._continuous
        assert calls is not None and continuous is not None
        book.solver_at = None
        worst = calls.event_mode(calls.component)
        if worst <= Status.WARNING:
            worst = max(worst, action())
        if worst > Status.WARNING:
            return worst
        status, function, ended = self._iterate(enter=False)
        if status > Status.WARNING:
            self.messages.append((status, f"{function} failed in the event at t = {book.now!r} s"))
            return status
        if ended:  # the next step returns Discard at once
            book.pending_end, book.continuous = book.now, False
            return max(worst, status)
        if not continuous.indicators():
            return continuous.failure[1]
        book.indicators = tuple(continuous.z)
        return max(worst, status)

    # ---- the step -----------------------------------------------------------------------------
    def stepper(self) -> Any:
        """A call `(t, h, noSetFMUStatePriorToCurrentPoint) -> status` that integrates [t, t+h]."""
        return self._step

    def _step(self, t: float, h: float, no_set_prior: Any) -> int:
        book, continuous, inputs = self._book, self._continuous, self._inputs
        book.ended_at = None
        if book.pending_end is not None:
            book.ended_at, book.pending_end = book.pending_end, None
            self.step_function = self.CALLS.NAMES["update"]
            return Status.DISCARD
        if continuous is None or inputs is None or not book.continuous:
            self.step_function = self.CALLS.NAMES["completed"]
            self.messages.append((Status.ERROR, "a step outside continuous-time mode (not initialized, or ended)"))
            return Status.ERROR
        self.step_function, continuous.worst, continuous.failure = "CVode", Status.OK, ("", Status.OK)
        inputs.start(t)
        try:
            if inputs.active:  # the inputs vary over the step: CVode's history says nothing of it
                book.solver_at = None
            return self._advance(continuous, t, t + h, bool(no_set_prior))
        finally:
            if inputs.active:
                book.solver_at = None
            inputs.stop()

    def _advance(self, continuous: Continuous, t: float, end: float, no_set_prior: bool) -> int:
        """From t (inputs just set) to end: events where they fall; the FMU at end, or where it ended."""
        book = self._book
        if not continuous.set_point(t, states=False):
            return self._failed(continuous)
        if (status := self._input_event(continuous, t)) > Status.WARNING:
            return status
        now = t  # the loop's invariant: the FMU is at `now`
        while True:
            event_time = book.next_event
            timed = event_time is not None and event_time <= end
            target = max(event_time, now) if timed and event_time is not None else end
            reason, now = self._segment(continuous, now, target, no_set_prior)
            if reason == Reason.FAILED:
                return self._failed(continuous)
            if reason == Reason.TERMINATE:
                return self._end(now, self.CALLS.NAMES["completed"])
            self.time = book.now = now
            if (reason != Reason.REACHED or timed) and (status := self._event(continuous, now)) > Status.WARNING:
                return status
            if reason == Reason.REACHED and target == end:
                break
        if not continuous.indicators():
            return self._failed(continuous)
        book.indicators = tuple(continuous.z)
        return continuous.worst

    def _segment(self, continuous: Continuous, now: float, target: float, no_set_prior: bool) -> tuple[Reason, float]:
        """Integrate from now to target, going on with CVode's history where it stands at now (and
        nothing changed since); a sliver of a few ulps is not integrated (the time moves on, the
        states stay)."""
        book = self._book
        if target - now <= _near(target):
            if target != now:
                book.solver_at = None
            return (Reason.REACHED if continuous.set_point(target, states=False) else Reason.FAILED), target
        limit = min(self._stop, book.next_event if book.next_event is not None and book.next_event > now
                    else self._stop)  # how far CVode may step past target: never past an event or the stop
        reason, reached = continuous.integrate(now, target, no_set_prior, resume=book.solver_at == now, limit=limit)
        book.solver_at = reached if reason == Reason.REACHED and continuous.resumable else None
        return reason, reached

    def _input_event(self, continuous: Continuous, t: float) -> int:
        """An event at t where an indicator's sign differs from the last step's end (an input jumped)."""
        previous = self._book.indicators
        if not continuous.nz or previous is None:
            return Status.OK
        if not continuous.indicators():
            return self._failed(continuous)
        if np.array_equal(continuous.z > 0, np.array(previous) > 0):
            return Status.OK
        return self._event(continuous, t)

    def _event(self, continuous: Continuous, now: float) -> int:
        status, function, ended = self._iterate(enter=True)
        if status > Status.WARNING:
            self.step_function = function
            return status
        if ended:
            return self._end(now, function)
        continuous.worst = max(continuous.worst, status)
        return status

    def _iterate(self, enter: bool) -> tuple[int, str, bool]:
        """The event iteration (ModelCalls2.iterate): (worst status, the call, terminateSimulation).
        Keeps the next time event, unless it is not after now (the past is no event to come);
        CVode restarts after it."""
        calls, book = self._calls, self._book
        assert calls is not None
        status, function, ended, next_time = calls.iterate(enter, self.messages)
        book.next_event = next_time if next_time is not None and next_time > book.now else None
        book.solver_at = None
        return status, function, ended

    def _end(self, now: float, function: str) -> int:
        book = self._book
        self.time = book.now = book.ended_at = now
        book.continuous, self.step_function = False, function
        return Status.DISCARD

    def _failed(self, continuous: Continuous) -> int:
        self.step_function, status = continuous.failure
        return status


class Me2Instance(ModelExchange, FmuInstance):
    """An FMI 2.0 Model Exchange instance (FmuInstance's calls, ModelExchange's step)."""

    TWIN, MODEL_CLASS, CALLS, GET_STATE = FmuInstance, FMU2Model, ModelCalls2, "fmi2GetFMUstate"

    def _instantiate_me(self, slave: FMU2Model) -> None:
        """fmpy's instantiate (fmi2ModelExchange for an FMU2Model)."""
        try:
            arm_log_proxy()
            slave.instantiate(callbacks=self._callbacks, loggingOn=True)
        except Exception as exc:
            raise FmiError("fmi2Instantiate", "failed", self.name, None, str(exc)) from None
        self._instantiated = True

    def _experiment_of_run(self, start: float, stop: float, tolerance: float | None) -> None:
        self._setup_experiment(start, stop, tolerance)


class Me3Instance(ModelExchange, Fmi3Instance):
    """An FMI 3.0 Model Exchange instance (Fmi3Instance's calls, ModelExchange's step)."""

    TWIN, MODEL_CLASS, CALLS, GET_STATE = Fmi3Instance, FMU3Model, ModelCalls3, "fmi3GetFMUState"

    def _instantiate_me(self, slave: FMU3Model) -> None:
        """fmi3InstantiateModelExchange."""
        resources = os.path.join(self._unzip_dir or "", "resources") + os.sep
        component = self._raw["fmi3InstantiateModelExchange"](
            self.name.encode("utf-8"), self.model.guid.encode("utf-8"), resources.encode("utf-8"), False, True,
            self._environment, LOG_MESSAGE)  # visible, loggingOn
        if not component:
            raise FmiError("fmi3InstantiateModelExchange", "failed", self.name, None,
                           "; ".join(text for _, text in self.messages))
        slave.component = component
        self._instantiated = True

    def _experiment_of_run(self, start: float, stop: float, tolerance: float | None) -> None:
        self._experiment = (start, stop, tolerance)  # for enter_initialization_mode
