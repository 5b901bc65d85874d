"""An FMU instance in a process of its own (`isolation = "process"`): IsolatedInstance answers the
instance protocol (fmi.protocol) by forwarding every call to the real instance, which a worker
process (fmi.isolated_worker) makes with `new_instance` and runs; the master cannot tell.

A crash of the FMU (a signal, abort(), exit()) ends the worker, not the run: the call it was in
returns fmi2Fatal (a prebound call) or raises FmuProcessDied, an FmiError naming the instance, the
call, the time and how the process ended, so the master stops with the rows so far. A call that
takes longer than the model's call_timeout, or in which the user stops the run, kills the worker
and ends the same way (fmi.isolated_link).

The per-step path (docs/isolation.md has the costs): the prebound calls work on regions of a block
of shared memory. A writer copies its values there and is queued; the step sends the queue, the
step and the reads the master made right after the last step as one batch (one round trip); the
readers then copy from the block. Any other call sends the queue first, so the FMU sees every call
in the master's order, and only a reader called with nothing in between is served from the batch.
FMU states are handles for the worker's state objects (a ctypes.c_void_p holding the handle).
"""

from __future__ import annotations

import ctypes
import dataclasses
import shutil
from collections import deque
from collections.abc import Callable
from typing import Any

from ..errors import FmiError
from ..model.fmu import ModelInfo
from .buffers import GETTERS, GETTERS3, SETTERS, SETTERS3
from .isolated_calls import Batch, reading, slow, writing
from .isolated_calls import stepper as batched_stepper
from .isolated_link import Link, WorkerDied
from .isolated_protocol import (
    COUNT,
    DATA_OFFSET,
    FREE_STATE,
    GET_STATE,
    RAISED,
    RUNNING,
    SET_STATE,
    STEP,
    STOPPED,
    FmuProcessDied,
    call_names,
    decode_error,
)

_QUERIES = frozenset({"kind", "count", "value_names", "getter_name", "setter_name", "terminated_at", "reusable",
                      "slow_read", "stepper", "bind"})  # calls that change nothing the FMU's outputs show


class IsolatedInstance:
    """The instance protocol, over a worker process that holds the real instance (made at open)."""

    def __init__(self, name: str, model: ModelInfo):
        self.name, self.model = name, model
        self.time: float | None = None  # the start, then the end of the last step: for errors
        self._static_step = self.step_function = "fmi3DoStep" if model.fmi3 else "fmi2DoStep"
        self.derivative_getter = "fmi3GetOutputDerivatives" if model.fmi3 else "fmi2GetRealOutputDerivatives"
        self._link: Link | None = None
        self._names = call_names(model.fmi3)
        self._op_names: list[str] = []  # the FMI call of each prebound call, by its index
        self._bindings: dict[tuple, tuple[int, int | None]] = {}
        self._answers: dict[tuple, Any] = {}
        self._batch = Batch()
        self._died_in: str | None = None  # the FMI call the worker died in
        self._unzip_dir: str | None = None  # the worker's, removed here if the worker cannot
        self._messages: deque[tuple[int, str]] = deque(maxlen=20)

    def __enter__(self) -> IsolatedInstance:
        return self

    def __exit__(self, *exc_info) -> None:
        self.close()

    # ---- life cycle ---------------------------------------------------------------------------
    def open(self, start: float, stop: float, keep_initial_state: bool = False) -> None:
        """Start the worker and open the real instance in it (as the in-process instance opens)."""
        self.time = start
        self._link = link = Link(self.name, self.model.call_timeout, _block_size(self.model))
        try:
            link.start()
        except OSError as exc:
            raise FmiError("start", "failed", self.name, None, f"cannot start the FMU's process: {exc}") from None
        self._views = link.views
        hosted = dataclasses.replace(self.model, isolation="none")
        self._take_statics(self._call("open", self.name, hosted, start, stop, keep_initial_state))

    def _take_statics(self, statics: dict) -> None:
        self._static_step = self.step_function = statics["step_function"]
        self.derivative_getter = statics["derivative_getter"] or self.derivative_getter
        self._unzip_dir = statics["unzip_dir"]

    def restart(self, start: float, stop: float, tolerance: float | None) -> bool:
        link = self._link
        if link is None or not link.alive:
            return False
        self._batch.reset()  # queued writes of the last run: the reset undoes them anyway
        self.time, self.step_function = start, self._static_step
        return bool(self._call("restart", start, stop, tolerance))

    def finish_run(self) -> None:
        self._call("finish_run")

    @property
    def reusable(self) -> bool:
        link = self._link
        return link is not None and link.alive and bool(self._call("reusable"))

    def close(self) -> None:
        """Terminate and free the real instance, end the worker. Raises FmuProcessDied if the worker
        dies in fmi2Terminate or fmi2FreeInstance (a death reported before is not reported again)."""
        link = self._link
        if link is None:
            return
        try:
            if link.alive:
                self._release()
        finally:
            link.quit()
            self._link = None
            if link.death is not None and self._unzip_dir:
                shutil.rmtree(self._unzip_dir, ignore_errors=True)

    def _release(self) -> None:
        self._batch.reset()
        try:
            self._call("finish_run")  # its own call: a death in it is named fmi2Terminate
        except FmuProcessDied:
            raise
        except FmiError:  # a failed fmi2Terminate: close() goes on, as the in-process close does
            pass
        self._call("close")

    def enter_initialization_mode(self) -> None:
        self._call("enter_initialization_mode")

    def exit_initialization_mode(self) -> None:
        self._call("exit_initialization_mode")

    def set_values(self, values: dict[str, Any]) -> None:
        self._call("set_values", dict(values))

    def terminated_at(self) -> float | None:
        return self._call("terminated_at")

    @property
    def messages(self) -> deque[tuple[int, str]]:
        """What the FMU logged at Warning or worse (the last few), as the worker's instance kept it
        (counted, where the worker's log is: fmu_log.FmuLog)."""
        link = self._link
        if link is not None and link.death is None:
            try:
                self._messages = _log_of(*link.call("messages"))
            except WorkerDied:
                pass
        return self._messages

    # ---- what the master asks of any FMI version ------------------------------------------------
    def kind(self, name: str) -> str:
        return self._answer("kind", name)

    def count(self, name: str) -> int:
        return self._answer("count", name)

    def value_names(self, name: str) -> list[str]:
        return list(self._answer("value_names", name))

    def getter_name(self, kind: str) -> str:
        return self._answer("getter_name", kind)

    def setter_name(self, kind: str) -> str:
        return self._answer("setter_name", kind)

    def _answer(self, method: str, argument: str) -> Any:
        """The worker's answer, kept (these depend on the model only); the function names of a
        worker that died come from the version's tables."""
        key = (method, argument)
        if key not in self._answers:
            try:
                self._answers[key] = self._call(method, argument)
            except FmuProcessDied:
                if method not in ("getter_name", "setter_name"):
                    raise
                names = (GETTERS3 if self.model.fmi3 else GETTERS) if method == "getter_name" else \
                    (SETTERS3 if self.model.fmi3 else SETTERS)
                return names.get(argument, method)
        return self._answers[key]

    # ---- failures -------------------------------------------------------------------------------
    def failure(self, function: str, status: int, time: float | None, variable: str | None = None) -> FmiError:
        """The typed error of a failed call, made by the real instance (with the FMU's own words);
        for a queued write that failed, named after it; for a dead worker, how it died."""
        late, self._batch.late = self._batch.late, None
        if late is not None:
            function, variable = late, None
        link = self._link
        if link is not None and link.death is None:
            try:
                error = decode_error(link.call("failure", function, status, time, variable))
                assert isinstance(error, FmiError), error
                return error
            except WorkerDied as death:
                self._died(death, function)
        if self._died_in is None:
            self._died_in = function
        return self._death_error(time)

    def _died(self, death: WorkerDied, function: str) -> None:
        self._died_in = self._died_in or function
        if self._unzip_dir:
            shutil.rmtree(self._unzip_dir, ignore_errors=True)

    def _death_error(self, time: float | None) -> FmuProcessDied:
        assert self._link is not None and self._link.death is not None
        death = self._link.death
        status = death.status or ("fmi3Fatal" if self.model.fmi3 else "fmi2Fatal")
        return FmuProcessDied(self._died_in or "?", status, self.name, time, death.why)

    # ---- calls ----------------------------------------------------------------------------------
    def _call(self, method: str, *args: Any, function: str | None = None, allowance: float = 0.0) -> Any:
        """A call of the worker, after the queued writes; a death in it raises FmuProcessDied.
        `allowance`: seconds it may take beyond the call timeout."""
        link = self._link
        assert link is not None, f"{self.name}: not opened, or closed"
        self._flush()
        if method not in _QUERIES:
            self._batch.fresh, self._batch.stepped = None, False
        try:
            return link.call(method, *args, allowance=allowance)
        except WorkerDied as death:
            self._died(death, function or self._names.get(method, method))
            raise self._death_error(self.time) from None

    def _flush(self) -> None:
        """Run the queued writes; raise the failure of one that failed."""
        if not self._batch.pending:
            return
        n = self._queue()
        stopped = self._exchange(n)
        if stopped < 0:
            raise self._death_error(self.time)
        if stopped < n:
            self._batch.late = None
            raise self.failure(self._op_names[self._views.codes[stopped]], self._views.status[stopped], self.time)

    def _queue(self) -> int:
        """The queued writes into the batch's first codes; their count."""
        pending = self._batch.pending
        n = len(pending)
        if n:
            codes = self._views.codes
            for k in range(n):
                codes[k] = pending[k]
            pending.clear()
            self._batch.fresh, self._batch.stepped = None, False
        return n

    def _exchange(self, count: int) -> int:
        """Run a batch of `count` ops: where it stopped (count: all ran), -1 if the worker died."""
        views, link = self._views, self._link
        assert link is not None
        views.control[COUNT] = count
        try:
            link.fast()
        except WorkerDied as death:
            self._died(death, self._name_of(views.codes[views.control[RUNNING]]))
            self.step_function = self._died_in or self.step_function
            return -1
        if views.control[RAISED]:
            raise decode_error(link.call("error"))
        return views.control[STOPPED]

    def _name_of(self, code: int) -> str:
        if code >= 0:
            return self._op_names[code] if code < len(self._op_names) else "?"
        return {STEP: self._static_step, GET_STATE: self._names["get_state"], SET_STATE: self._names["set_state"],
                FREE_STATE: self._names["free_state"]}.get(code, "?")

    # ---- prebound calls (per-step path) ---------------------------------------------------------
    def reader(self, kind: str, names: list[str], buffer) -> Callable[[], int]:
        index, offset = self._bind("reader", kind, names, 0, buffer)
        return slow(self, index, kind, buffer, False) if offset is None else reading(self, index, offset, buffer)

    def writer(self, kind: str, names: list[str], buffer) -> Callable[[], int]:
        index, offset = self._bind("writer", kind, names, 0, buffer)
        return slow(self, index, kind, buffer, True) if offset is None else writing(self, index, offset, buffer)

    def derivative_reader(self, names: list[str], order: int, buffer) -> Callable[[], int]:
        index, offset = self._bind("derivative_reader", "Real", names, order, buffer)
        return slow(self, index, "Real", buffer, False) if offset is None else reading(self, index, offset, buffer)

    def derivative_writer(self, names: list[str], order: int, buffer) -> Callable[[], int]:
        index, offset = self._bind("derivative_writer", "Real", names, order, buffer)
        return slow(self, index, "Real", buffer, True) if offset is None else writing(self, index, offset, buffer)

    def _bind(self, role: str, kind: str, names: list[str], order: int, buffer) -> tuple[int, int | None]:
        """The index of the worker's call of `role` on `names` (one per role, names and buffer
        shape, bound again on each call: a restarted instance's calls are new) and the offset of
        its region in the block (None: its values cross as a call)."""
        link = self._link
        assert link is not None, f"{self.name}: not opened, or closed"
        numeric = kind not in ("String", "Binary")
        code = buffer._type_._type_ if numeric else ""
        length = len(buffer) if numeric or kind == "String" else len(buffer.values)
        key = (role, kind, tuple(names), order, code, length)
        if key not in self._bindings:
            offset = link.allocate(ctypes.sizeof(buffer)) if numeric else None
            self._bindings[key] = (len(self._op_names), offset)
            self._op_names.append(self._function_of(role, kind))
        index, offset = self._bindings[key]
        self._call("bind", index, role, kind, list(names), order, code, length, offset)
        return index, offset

    def stepper(self) -> Callable[[float, float, Any], int]:
        """The step as a batch: the queued writes, the step, the reads learned after earlier steps."""
        return batched_stepper(self)

    def _function_of(self, role: str, kind: str) -> str:
        if role == "reader":
            return self.getter_name(kind)
        if role == "writer":
            return self.setter_name(kind)
        return self.derivative_getter if role == "derivative_reader" else "fmi2SetRealInputDerivatives"

    # ---- FMU states: handles of the worker's state objects ---------------------------------------
    def get_state(self, state: ctypes.c_void_p | None = None) -> ctypes.c_void_p:
        handle = self._state_op(GET_STATE, state.value or 0 if state is not None else 0)
        if state is None:
            return ctypes.c_void_p(handle)
        state.value = handle
        return state

    def set_state(self, state: ctypes.c_void_p) -> None:
        self._state_op(SET_STATE, state.value or 0)
        self._batch.fresh, self._batch.stepped = None, False

    def free_state(self, state: ctypes.c_void_p) -> None:
        link = self._link
        if state and link is not None and link.death is None:
            self._state_op(FREE_STATE, state.value or 0)

    def _state_op(self, code: int, handle: int) -> int:
        n = self._queue()
        views = self._views
        views.codes[n], views.args[n] = code, handle
        stopped = self._exchange(n + 1)
        if stopped < 0:
            raise self._death_error(self.time)
        if stopped < n:
            raise self.failure(self._op_names[views.codes[stopped]], views.status[stopped], self.time)
        return views.results[n]

    def serialized_state(self) -> bytes:
        return self._call("serialized_state")

    def restore_serialized_state(self, data: bytes) -> None:
        self._call("restore_serialized_state", bytes(data))


def _log_of(recent: list, first: list | None, counts: dict | None) -> deque[tuple[int, str]]:
    """The worker's log as the master's process keeps one: a deque, or a FmuLog with its counts."""
    if first is None or counts is None:
        return deque(recent, maxlen=20)
    from .fmu_log import FmuLog

    log = FmuLog(recent, maxlen=20)
    log.first, log.counts = list(first), dict(counts)
    return log


def _block_size(model: ModelInfo) -> int:
    """Bytes of shared memory for the value regions: room for every value in every kind of call
    many times over (pages are only used where they are written)."""
    values = sum(v.count for v in model.variables.values())
    size = DATA_OFFSET + 32 * 8 * (values + 16)
    return max(1 << 16, (size + 4095) // 4096 * 4096)

