"""The wire between an IsolatedInstance (fmi.isolated, in the master's process) and its worker
(fmi.isolated_worker, the process that hosts the real instance).

Two channels, both set up when the worker starts:

- a shared-memory block (a memfd both processes map): the control words of a *batch* and the value
  regions of the prebound calls. A batch is a list of op codes, run in order by the worker until one
  returns worse than fmi2Warning: a prebound reader/writer (its index), the step, or an FMU-state op
  (its handle as argument). The parent copies between the master's ctypes buffer and the region of a
  call, so values never cross as Python objects.
- a Unix stream socket: the worker says READY once it has started; one byte wakes it for a batch
  (FAST) and one byte answers it; any other call (life cycle, set_values, serialization, ...) is
  CALL + length + pickle, answered the same way with (ok, value) or (False, an encoded exception).

A batch leaves, per op, its status and (for get_state) the handle, and says where it stopped and
whether an op raised (the exception is then fetched by the call "error").
"""

from __future__ import annotations

import builtins
import ctypes
import pickle
import signal
import struct
from typing import Any

from ..errors import FmiError, OrchestratorError, UserError

FAST, CALL, QUIT, READY = b"F", b"C", b"Q", b"R"
LENGTH = struct.Struct("<Q")

# control words (int64), at the start of the block
COUNT, STOPPED, RAISED, NO_SET_PRIOR, RUNNING = range(5)
CONTROL_WORDS = 8
MAX_OPS = 64  # ops in one batch
# op codes below 0; a prebound call is its index (>= 0)
STEP, GET_STATE, SET_STATE, FREE_STATE = -1, -2, -3, -4
TIMES_OFFSET = CONTROL_WORDS * 8  # two doubles: t and h of the step
CODES_OFFSET = 128
ARGS_OFFSET = CODES_OFFSET + MAX_OPS * 8
STATUS_OFFSET = ARGS_OFFSET + MAX_OPS * 8
RESULTS_OFFSET = STATUS_OFFSET + MAX_OPS * 8
DATA_OFFSET = 4096  # the value regions of the prebound calls start here

# ctypes simple types by their struct code: how a buffer's element type crosses the wire
C_TYPE_OF_CODE: dict[str, Any] = {t._type_: t for t in (  # type: ignore[attr-defined]
    ctypes.c_double, ctypes.c_float, ctypes.c_int8, ctypes.c_uint8, ctypes.c_int16, ctypes.c_uint16,
    ctypes.c_int32, ctypes.c_uint32, ctypes.c_int64, ctypes.c_uint64, ctypes.c_long, ctypes.c_ulong,
    ctypes.c_longlong, ctypes.c_ulonglong, ctypes.c_bool)}


class Views:
    """The control block of a shared-memory map as memoryviews (item access costs ~30 ns)."""

    def __init__(self, block: Any):
        whole = memoryview(block)
        self.control = whole[:TIMES_OFFSET].cast("q")
        self.times = whole[TIMES_OFFSET:TIMES_OFFSET + 16].cast("d")
        self.codes = whole[CODES_OFFSET:ARGS_OFFSET].cast("q")
        self.args = whole[ARGS_OFFSET:STATUS_OFFSET].cast("q")
        self.status = whole[STATUS_OFFSET:RESULTS_OFFSET].cast("q")
        self.results = whole[RESULTS_OFFSET:RESULTS_OFFSET + MAX_OPS * 8].cast("q")


class FmuProcessDied(FmiError):
    """The worker hosting an instance ended inside a call (a signal, abort(), exit(), or killed
    because the call took too long or the user stopped the run): "plant: fmi2DoStep at t = 0.3 s:
    the FMU's process died of SIGSEGV"."""

    def __init__(self, function: str, status: str, instance: str, time: float | None, detail: str = ""):
        super().__init__(function, status, instance, time, detail)
        at = "" if time is None else f" at t = {time:.6g} s"
        self.args = (f"{instance}: {function}{at}: {detail}",)

    def __str__(self) -> str:
        return str(self.args[0])


def frame(kind: bytes, value: Any) -> bytes:
    payload = pickle.dumps(value, protocol=pickle.HIGHEST_PROTOCOL)
    return kind + LENGTH.pack(len(payload)) + payload


def encode_error(exc: BaseException) -> tuple:
    """An exception as plain values (FmiError and UserError do not survive pickling whole)."""
    if isinstance(exc, FmuProcessDied):
        return ("FmuProcessDied", (exc.function, exc.status, exc.instance, exc.time, exc.detail))
    if isinstance(exc, FmiError):
        return ("FmiError", (exc.function, exc.status, exc.instance, exc.time, exc.detail))
    if isinstance(exc, UserError):
        return ("UserError", (exc.problems,))
    if isinstance(exc, OrchestratorError):
        return ("OrchestratorError", (type(exc).__name__, str(exc)))
    return ("other", (type(exc).__name__, str(exc)))


def decode_error(encoded: tuple) -> BaseException:
    """The exception encode_error described: a builtin one by its own type, others as RuntimeError."""
    kind, fields = encoded
    if kind == "FmiError":
        return FmiError(*fields)
    if kind == "FmuProcessDied":
        return FmuProcessDied(*fields)
    if kind == "UserError":
        return UserError(*fields)
    name, text = fields
    if kind == "OrchestratorError":
        return OrchestratorError(text)
    found = getattr(builtins, name, None)
    if isinstance(found, type) and issubclass(found, Exception):
        try:
            return found(text)
        except TypeError:
            pass
    return RuntimeError(f"{name}: {text}")


def death_of(returncode: int | None) -> str:
    """What ended a worker, from its exit status (Popen.returncode: -N for signal N)."""
    if returncode is None:
        return "the FMU's process closed its connection"
    if returncode < 0:
        try:
            name = signal.Signals(-returncode).name
        except ValueError:
            name = f"signal {-returncode}"
        return f"the FMU's process died of {name}"
    return f"the FMU's process exited with code {returncode} (the FMU ended it)"


def call_names(fmi3: bool) -> dict[str, str]:
    """The FMI call each forwarded method makes (or mostly makes), for a worker that died in it."""
    v = "3" if fmi3 else "2"
    state = "State" if fmi3 else "state"
    return {"open": "fmi3InstantiateCoSimulation" if fmi3 else "fmi2Instantiate", "restart": f"fmi{v}Reset",
            "finish_run": f"fmi{v}Terminate", "close": f"fmi{v}FreeInstance",
            "enter_initialization_mode": f"fmi{v}EnterInitializationMode",
            "exit_initialization_mode": f"fmi{v}ExitInitializationMode", "set_values": f"fmi{v}SetXxx",
            "terminated_at": "fmi3DoStep" if fmi3 else "fmi2GetBooleanStatus",
            "get_state": f"fmi{v}GetFMU{state}", "set_state": f"fmi{v}SetFMU{state}",
            "free_state": f"fmi{v}FreeFMU{state}",
            "serialized_state": "fmi3SerializeFMUState" if fmi3 else "fmi2SerializeFMUstate",
            "restore_serialized_state": "fmi3DeserializeFMUState" if fmi3 else "fmi2DeSerializeFMUstate"}
