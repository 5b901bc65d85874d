"""What the Model Exchange instances (fmi.me_instance) add to their Co-Simulation twins, the same
for FMI 2.0 and 3.0: `ModelCalls2` / `ModelCalls3`, the Model Exchange calls bound once on the
FMU's library (time, states, derivatives, event indicators, nominals, the modes, the completed
integrator step, the event iteration); the `InputPolynomials` the master's interpolated inputs
become; the `Book` of what an instance knows besides the FMU's own state, kept with FMU states and
appended to serialized ones; and the watched writers of inputs.

The prototypes take every pointer as a plain address, so that a right-hand-side evaluation passes
CVode's vectors as they come (no ctypes pointer objects, no argument checks).
"""

from __future__ import annotations

import ctypes
import dataclasses
import json
import struct
from collections import deque
from collections.abc import Callable
from ctypes import CFUNCTYPE, c_bool, c_double, c_int, c_size_t, c_uint, c_void_p
from dataclasses import dataclass, field
from typing import Any, ClassVar

from ..errors import FmiError
from .fmi3_instance import MAX_EVENT_ITERATIONS
from .fmpy_bridge import RAW_FUNCTIONS3
from .status import Status

_TIME = CFUNCTYPE(c_int, c_void_p, c_double)  # fmi2SetTime(c, t)
_VECTOR = CFUNCTYPE(c_int, c_void_p, c_void_p, c_size_t)  # states, derivatives, indicators, nominals
_MODE = CFUNCTYPE(c_int, c_void_p)  # fmi2EnterEventMode(c), fmi2EnterContinuousTimeMode(c)
_COMPLETED2 = CFUNCTYPE(c_int, c_void_p, c_int, c_void_p, c_void_p)
_COMPLETED3 = CFUNCTYPE(c_int, c_void_p, c_bool, c_void_p, c_void_p)
_NEW_DISCRETE_STATES2 = CFUNCTYPE(c_int, c_void_p, c_void_p)  # fmi2NewDiscreteStates(c, &eventInfo)
_UPDATE_DISCRETE_STATES3 = CFUNCTYPE(c_int, c_void_p, *([c_void_p] * 6))
_SET_REAL2 = CFUNCTYPE(c_int, c_void_p, c_void_p, c_size_t, c_void_p)  # fmi2SetReal(c, vr, nvr, values)
_SET_FLOAT64 = CFUNCTYPE(c_int, c_void_p, c_void_p, c_size_t, c_void_p, c_size_t)


class _EventInfo2(ctypes.Structure):  # fmi2EventInfo
    _fields_ = [("newDiscreteStatesNeeded", c_int), ("terminateSimulation", c_int),
                ("nominalsOfContinuousStatesChanged", c_int), ("valuesOfContinuousStatesChanged", c_int),
                ("nextEventTimeDefined", c_int), ("nextEventTime", c_double)]


Update = tuple[int, bool, bool, float | None]  # an event update's status, again, terminate, next time event


class ModelCalls2:
    """The FMI 2.0 Model Exchange calls of one instance (`component`)."""

    PREFIX = "fmi2"
    FUNCTIONS: ClassVar[tuple[str, ...]] = ()  # what fmpy must have loaded (fmpy_bridge), set below
    NAMES = {"time": "fmi2SetTime", "set_states": "fmi2SetContinuousStates",
             "get_states": "fmi2GetContinuousStates", "derivatives": "fmi2GetDerivatives",
             "indicators": "fmi2GetEventIndicators", "nominals": "fmi2GetNominalsOfContinuousStates",
             "event_mode": "fmi2EnterEventMode", "continuous_mode": "fmi2EnterContinuousTimeMode",
             "completed": "fmi2CompletedIntegratorStep", "update": "fmi2NewDiscreteStates", "real": "fmi2SetReal"}

    def __init__(self, dll: Any, component: int):
        names = self.NAMES
        self.component = component
        self.set_time = _TIME((names["time"], dll))
        self.set_states, self.get_states, self.derivatives, self.indicators, self.nominals = (
            _VECTOR((names[key], dll)) for key in ("set_states", "get_states", "derivatives", "indicators", "nominals"))
        self.event_mode, self.continuous_mode = (_MODE((names[key], dll)) for key in ("event_mode", "continuous_mode"))
        self._enter, self._terminate = self._flag_type(), self._flag_type()
        self._p_enter, self._p_terminate = ctypes.addressof(self._enter), ctypes.addressof(self._terminate)
        self._bind_own(dll)

    _flag_type: type = c_int  # fmi2Boolean

    def _bind_own(self, dll: Any) -> None:
        self._completed = _COMPLETED2(("fmi2CompletedIntegratorStep", dll))
        self._update = _NEW_DISCRETE_STATES2(("fmi2NewDiscreteStates", dll))
        self._set_real = _SET_REAL2(("fmi2SetReal", dll))
        self._info = _EventInfo2()

    def completed(self, no_set_prior: bool) -> tuple[int, bool, bool]:
        """fmi2CompletedIntegratorStep: (status, enterEventMode, terminateSimulation)."""
        status = self._completed(self.component, 1 if no_set_prior else 0, self._p_enter, self._p_terminate)
        return status, bool(self._enter.value), bool(self._terminate.value)

    def update(self) -> Update:
        """fmi2NewDiscreteStates once."""
        info = self._info
        info.newDiscreteStatesNeeded = info.terminateSimulation = info.nextEventTimeDefined = 0
        status = self._update(self.component, ctypes.addressof(info))
        return (status, bool(info.newDiscreteStatesNeeded), bool(info.terminateSimulation),
                info.nextEventTime if info.nextEventTimeDefined else None)

    def iterate(self, enter: bool, messages: deque) -> tuple[int, str, bool, float | None]:
        """(Enter event mode,) update the discrete states until they settle, enter continuous-time
        mode: (worst status, the call it names, terminateSimulation, the next time event)."""
        names, component = self.NAMES, self.component
        worst = self.event_mode(component) if enter else Status.OK
        if worst > Status.WARNING:
            return worst, names["event_mode"], False, None
        for _ in range(MAX_EVENT_ITERATIONS):
            status, again, terminate, next_time = self.update()
            worst = max(worst, status)
            if status > Status.WARNING or terminate:
                return worst, names["update"], terminate and status <= Status.WARNING, None
            if not again:
                break
        else:
            messages.append((Status.ERROR, f"discrete states still changing after {MAX_EVENT_ITERATIONS} "
                                           f"{names['update']} calls"))
            return Status.ERROR, names["update"], False, None
        return max(worst, self.continuous_mode(component)), names["continuous_mode"], False, next_time

    def real_setter(self, references: Any, values: Any) -> Callable[[], int]:
        """A call () -> status setting the Real (Float64) scalars `references` from `values`."""
        set_real, component, count = self._set_real, self.component, len(references)
        p_refs, p_values = ctypes.addressof(references), ctypes.addressof(values)
        return lambda: set_real(component, p_refs, count, p_values)


class ModelCalls3(ModelCalls2):
    """The FMI 3.0 Model Exchange calls: the same, named otherwise, with fmi3Boolean flags."""

    NAMES = {key: name.replace("fmi2", "fmi3") for key, name in ModelCalls2.NAMES.items()} | {
        "derivatives": "fmi3GetContinuousStateDerivatives", "update": "fmi3UpdateDiscreteStates",
        "real": "fmi3SetFloat64"}
    _flag_type = c_bool

    def _bind_own(self, dll: Any) -> None:
        self._completed3 = _COMPLETED3(("fmi3CompletedIntegratorStep", dll))
        self._update3 = _UPDATE_DISCRETE_STATES3(("fmi3UpdateDiscreteStates", dll))
        self._set_float64 = _SET_FLOAT64(("fmi3SetFloat64", dll))
        self._flags = (c_bool * 5)()  # needUpdate, terminate, nominalsChanged, valuesChanged, timeDefined
        self._next_time = c_double()
        size = ctypes.sizeof(c_bool)
        self._pointers = [ctypes.addressof(self._flags) + k * size for k in range(5)] + [
            ctypes.addressof(self._next_time)]

    def completed(self, no_set_prior: bool) -> tuple[int, bool, bool]:
        status = self._completed3(self.component, bool(no_set_prior), self._p_enter, self._p_terminate)
        return status, bool(self._enter.value), bool(self._terminate.value)

    def update(self) -> Update:
        flags = self._flags
        ctypes.memset(flags, 0, ctypes.sizeof(flags))
        status = self._update3(self.component, *self._pointers)
        return status, bool(flags[0]), bool(flags[1]), self._next_time.value if flags[4] else None

    def real_setter(self, references: Any, values: Any) -> Callable[[], int]:
        set_float64, component, count = self._set_float64, self.component, len(references)
        p_refs, p_values = ctypes.addressof(references), ctypes.addressof(values)
        return lambda: set_float64(component, p_refs, count, p_values, count)


# what fmpy must have loaded (fmpy_bridge) for an instance: its twin's calls and the ones above
ModelCalls2.FUNCTIONS = tuple(f"fmi2{name}" for name in (
    "SetupExperiment", "EnterInitializationMode", "ExitInitializationMode", "Terminate", "Reset", "GetFMUstate",
    "SetFMUstate", "FreeFMUstate", *(f"{verb}{kind}" for kind in ("Real", "Integer", "Boolean", "String")
                                     for verb in ("Get", "Set")))) + tuple(ModelCalls2.NAMES.values())
ModelCalls3.FUNCTIONS = tuple(name for name in RAW_FUNCTIONS3 if name not in {
    "fmi3InstantiateCoSimulation", "fmi3DoStep", "fmi3EnterStepMode"}) + tuple(ModelCalls3.NAMES.values()) + (
    "fmi3InstantiateModelExchange",)


class _Polynomial:
    """One group of interpolated inputs: u(t) = u0 + u1 (t - t0) + u2 (t - t0)^2 / 2 for the
    continuous ones (`index`: their places in the master's buffers)."""

    def __init__(self, calls: ModelCalls2, references: list[int], index: list[int], values: Any):
        self.index, self.u0 = index, values  # the writer's buffer: the value at the step's start
        self.orders: dict[int, Any] = {}  # order -> the derivative writer's buffer
        self.pending = False  # derivatives were written for the next step
        self.refs = (c_uint * len(references))(*references)
        self.out = (c_double * len(references))()
        self.set = calls.real_setter(self.refs, self.out)
        self.coefficients: list[tuple[float, float, float]] = []

    def take(self) -> bool:
        """The coefficients for the step starting now; False if all derivatives are zero."""
        u0, first, second = self.u0, self.orders.get(1), self.orders.get(2)
        self.coefficients = [(float(u0[j]), float(first[j]) if first is not None else 0.0,
                              0.5 * float(second[j]) if second is not None else 0.0) for j in self.index]
        self.pending = False
        return any(a or b for _, a, b in self.coefficients)

    def apply(self, dt: float) -> int:
        out = self.out
        for k, (c0, c1, c2) in enumerate(self.coefficients):
            out[k] = c0 + dt * (c1 + dt * c2)
        return self.set()


class InputPolynomials:
    """The master's interpolated inputs (derivative writers after the value's writer): kept for the
    step that follows only, and set at every evaluation of that step (`apply`) where a derivative
    is nonzero. Held inputs (no derivative written, or all zero) cost nothing."""

    def __init__(self, calls: ModelCalls2):
        self.calls = calls
        self.values: dict[tuple[str, ...], Any] = {}  # the Real writers' buffers by their names
        self._groups: dict[tuple[str, ...], _Polynomial] = {}
        self.active: list[_Polynomial] = []
        self.t0 = 0.0

    def derivative_writer(self, names: list[str], order: int, buffer: Any, references: list[int],
                          continuous: list[bool]) -> Callable[[], int]:
        key = tuple(names)
        if order not in (1, 2):
            raise ValueError(f"input derivatives of order {order}: the integrator interpolates up to order 2")
        if key not in self.values:
            raise ValueError(f"derivatives of {', '.join(names)} before a writer of their values")
        group = self._groups.get(key)
        if group is None:
            index = [j for j, flag in enumerate(continuous) if flag]  # a discrete input stays as set
            group = self._groups[key] = _Polynomial(self.calls, [references[j] for j in index], index,
                                                    self.values[key])
        group.orders[order] = buffer

        def written() -> int:
            group.pending = True
            return 0

        return written

    def start(self, t0: float) -> None:
        """The step from t0 begins: the polynomials written for it become active."""
        self.t0 = t0
        self.active = [group for group in self._groups.values() if group.pending and group.take()]

    def apply(self, t: float) -> int:
        """Set every active input to u(t): the worst status."""
        worst, dt = 0, t - self.t0
        for group in self.active:
            worst = max(worst, group.apply(dt))
        return worst

    def stop(self) -> None:
        self.active = []
        for group in self._groups.values():
            group.pending = False


def snapshot(kind: str, buffer: Any) -> bytes:
    """The values in a writer's buffer as bytes, to see whether they changed (strings and binaries
    by their contents, not their pointers)."""
    if kind == "String":
        return b"\0".join(len(v or b"").to_bytes(8, "little") + (v or b"") for v in buffer)
    if kind == "Binary":
        return b"\0".join(n.to_bytes(8, "little") + (ctypes.string_at(p, n) if p and n else b"")
                          for p, n in zip(buffer.values, buffer.sizes))
    return bytes(memoryview(buffer).cast("B"))


@dataclass
class Book:
    """What a Model Exchange instance knows besides the FMU's own state; `copy()` is kept with an
    FMU state, `pack()` appended to a serialized one."""

    now: float = 0.0  # where the FMU is
    next_event: float | None = None  # the next time event
    indicators: tuple[float, ...] | None = None  # the event indicators at the last step's end
    discrete: dict[str, bytes] = field(default_factory=dict)  # a discrete writer's key -> what it set last
    continuous: bool = False  # in continuous-time mode
    pending_end: float | None = None  # the FMU ended the run in an event between steps
    solver_at: float | None = None  # where CVode stands, its history valid for the FMU (never kept)
    ended_at: float | None = None  # terminated_at() (never kept)

    def copy(self) -> Book:
        return dataclasses.replace(self, discrete=dict(self.discrete), solver_at=None, ended_at=None)

    def restore(self, kept: Book) -> None:
        """Back to what `kept` knew, in place (the writers hold this Book)."""
        for name in (f.name for f in dataclasses.fields(self)):
            setattr(self, name, getattr(kept, name))
        self.discrete, self.solver_at, self.ended_at = dict(kept.discrete), None, None

    def pack(self) -> bytes:
        """JSON (floats round-trip exactly), its length and a tag with the format's version."""
        record = json.dumps({"now": self.now, "next_event": self.next_event, "indicators": self.indicators,
                             "discrete": {key: value.hex() for key, value in self.discrete.items()},
                             "continuous": self.continuous, "pending_end": self.pending_end}).encode()
        return record + _TRAILER.pack(len(record), _TAG)

    @staticmethod
    def unpack(data: bytes) -> tuple[bytes, Book]:
        """(the FMU's serialized state, the Book) of what pack() appended; ValueError if there is none."""
        if len(data) < _TRAILER.size:
            raise ValueError("too short for a Model Exchange instance's state")
        size, tag = _TRAILER.unpack_from(data, len(data) - _TRAILER.size)
        start = len(data) - _TRAILER.size - size
        if tag != _TAG or start < 0:
            raise ValueError("not a state a Model Exchange instance serialized (or of another version)")
        fields = json.loads(bytes(data[start:len(data) - _TRAILER.size]))
        indicators = fields["indicators"]
        return bytes(data[:start]), Book(
            fields["now"], fields["next_event"], None if indicators is None else tuple(indicators),
            {key: bytes.fromhex(value) for key, value in fields["discrete"].items()}, fields["continuous"],
            fields["pending_end"])


class KeptStates:
    """The FMU-state calls of a Model Exchange instance: its twin's (TWIN), with the Book kept per
    state object (what a rollback must find again) and appended to serialized states."""

    TWIN: ClassVar[Any]
    CALLS: ClassVar[type[ModelCalls2]]
    name: str
    time: float | None
    _book: Book
    _kept: dict[int, Book]  # FMU state object -> what the instance knew then

    def _resume(self, kept: Book | None) -> None:
        """What the instance knew when the FMU state was taken (None: a state of unknown origin)."""
        self._book.restore(kept if kept is not None else Book(self._book.now, continuous=self._book.continuous))
        self.time = self._book.now

    def get_state(self, state: ctypes.c_void_p | None = None) -> ctypes.c_void_p:
        before = state.value if state is not None else None
        state = self.TWIN.get_state(self, state)
        if before is not None and before != state.value:
            self._kept.pop(before, None)
        self._kept[state.value or 0] = self._book.copy()
        self._book.solver_at = None  # a step from here, and its retry after set_state, both restart CVode
        return state

    def set_state(self, state: ctypes.c_void_p) -> None:
        self.TWIN.set_state(self, state)
        self._resume(self._kept.get(state.value or 0))

    def free_state(self, state: ctypes.c_void_p) -> None:
        self._kept.pop(state.value or 0, None)
        self.TWIN.free_state(self, state)

    def serialized_state(self) -> bytes:
        """The twin's serialized FMU state, with what the instance knows appended (Book.pack)."""
        return bytes(self.TWIN.serialized_state(self)) + self._book.pack()

    def restore_serialized_state(self, data: bytes) -> None:
        try:
            state, kept = Book.unpack(data)
        except ValueError as exc:
            raise FmiError(self.CALLS.PREFIX + "DeSerializeFMUstate", "failed", self.name, self.time,
                           str(exc)) from None
        self.TWIN.restore_serialized_state(self, state)
        self._resume(kept)


_TAG = b"orchME\x00\x01"  # appended to an FMU's serialized state after the record and its length
_TRAILER = struct.Struct("<Q8s")


def watched_writer(kind: str, buffer: Any, write: Callable[[], int], key: str | None, book: Book,
                   in_event: Callable[[Callable[[], int]], int]) -> Callable[[], int]:
    """The twin's writer of inputs, watched. Continuous ones (key None) are set as they come; when
    they change, CVode's history ends (book.solver_at). Discrete ones are set in an event
    (`in_event`) during a run, and only where they changed (book.discrete[key])."""
    if key is None:
        last = [b""]

        def write_continuous() -> int:
            values = snapshot(kind, buffer)
            if values != last[0]:  # the input jumps here
                last[0], book.solver_at = values, None
            return write()

        return write_continuous

    def write_discrete() -> int:
        values = snapshot(kind, buffer)
        if book.continuous and book.discrete.get(key) == values:
            return Status.OK
        status = in_event(write) if book.continuous else write()
        if status <= Status.WARNING:
            book.discrete[key] = values
        return status

    return write_discrete
