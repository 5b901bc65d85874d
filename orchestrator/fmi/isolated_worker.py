"""The process that hosts one isolated FMU instance (fmi.isolated): it makes the real instance
(`new_instance`, any FMI version and interface) and runs what the parent sends over the wire that
fmi.isolated_protocol describes, until the parent says QUIT or goes away.

`python -m orchestrator.fmi.isolated_worker PARENT_PID SOCKET_FD MEMORY_FD SIZE`. It dies with its
parent (PR_SET_PDEATHSIG) and ignores Ctrl-C and SIGTERM: the parent decides when it ends, and
kills it (SIGKILL) when a call takes too long or the user stops the run.
"""

from __future__ import annotations

import ctypes
import itertools
import mmap
import os
import pickle
import signal
import socket
import sys
from collections.abc import Callable
from typing import Any

from .buffers import TypedBuffer
from .isolated_protocol import (
    C_TYPE_OF_CODE,
    CALL,
    COUNT,
    FAST,
    GET_STATE,
    LENGTH,
    NO_SET_PRIOR,
    RAISED,
    READY,
    RUNNING,
    SET_STATE,
    STEP,
    STOPPED,
    Views,
    encode_error,
    frame,
)

_PR_SET_PDEATHSIG = 1
_WARNING = 1  # fmi2Warning: the last status after which a batch goes on
# the instance's methods the parent may call by name (the others are the worker's own `call_*`)
FORWARDED = frozenset({"restart", "finish_run", "enter_initialization_mode", "exit_initialization_mode",
                       "set_values", "terminated_at", "kind", "count", "value_names", "getter_name",
                       "setter_name", "serialized_state", "restore_serialized_state"})


class Worker:
    def __init__(self, connection: socket.socket, block: mmap.mmap):
        self.connection, self.block, self.fd = connection, block, connection.fileno()
        self.views = Views(block)
        self.instance: Any = None
        self.ops: list[Callable[[], int]] = []  # the prebound calls, by the index the parent gave them
        self.slow: dict[int, tuple[str, Any]] = {}  # index -> (kind, own buffer) of String and Binary calls
        self.step: Callable[..., int] | None = None
        self.states: dict[int, Any] = {}  # handle -> the instance's FMU state object
        self.handles = itertools.count(1)
        self.error: BaseException | None = None  # what an op of the last batch raised

    def serve(self) -> None:
        try:
            os.write(self.fd, READY)
            while True:
                kind = os.read(self.fd, 1)
                if kind == FAST:
                    self.batch()
                    os.write(self.fd, FAST)
                elif kind == CALL:
                    method, args = pickle.loads(self.receive(LENGTH.unpack(self.receive(LENGTH.size))[0]))
                    self.connection.sendall(frame(CALL, self.answer(method, args)))
                else:  # QUIT, or the parent is gone
                    return
        except OSError:  # the parent is gone
            return
        finally:
            if self.instance is not None:
                self.instance.close()

    def receive(self, size: int) -> bytes:
        data = bytearray()
        while len(data) < size:
            chunk = self.connection.recv(size - len(data))
            if not chunk:
                raise SystemExit(0)  # the parent is gone mid-message
            data += chunk
        return bytes(data)

    def answer(self, method: str, args: tuple) -> tuple[bool, Any]:
        try:
            own = getattr(self, f"call_{method}", None)
            if own is not None:
                return True, own(*args)
            if method not in FORWARDED:
                raise ValueError(f"no such call: {method}")
            return True, getattr(self.instance, method)(*args)
        except Exception as exc:  # noqa: BLE001 - every failure goes back to the parent, which raises it
            return False, encode_error(exc)

    # ---- the per-step path ----------------------------------------------------------------------
    def batch(self) -> None:
        """Run the batch's ops in order, up to the first that fails (worse than fmi2Warning) or raises."""
        views, ops = self.views, self.ops
        control, codes, status, times = views.control, views.codes, views.status, views.times
        count = control[COUNT]
        control[RAISED] = 0
        stopped = count
        for i in range(count):
            control[RUNNING] = i  # what the parent names if this process dies now
            code = codes[i]
            try:
                if code >= 0:
                    result = ops[code]()
                elif code == STEP:
                    result = self.step(times[0], times[1], control[NO_SET_PRIOR])  # type: ignore[misc]
                else:
                    result = self.state_op(code, i)
            except Exception as exc:  # noqa: BLE001 - the parent fetches and raises it ("error")
                self.error, control[RAISED], stopped = exc, 1, i
                break
            status[i] = result
            if result > _WARNING:
                stopped = i
                break
        control[STOPPED] = stopped

    def state_op(self, code: int, i: int) -> int:
        handle = self.views.args[i]
        if code == GET_STATE:
            state = self.instance.get_state(self.states[handle] if handle else None)
            handle = handle or next(self.handles)
            self.states[handle] = state
            self.views.results[i] = handle
        elif code == SET_STATE:
            self.instance.set_state(self.states[handle])
        else:
            state = self.states.pop(handle, None)
            if state is not None:
                self.instance.free_state(state)
        return 0

    # ---- the worker's own calls -----------------------------------------------------------------
    def call_open(self, name: str, model: Any, start: float, stop: float, keep_initial_state: bool) -> dict:
        from . import new_instance

        self.instance = new_instance(name, model)
        self.instance.open(start, stop, keep_initial_state)
        _count_log(self.instance)
        return self.call_statics()

    def call_statics(self) -> dict:
        return {"step_function": self.instance.step_function,
                "derivative_getter": getattr(self.instance, "derivative_getter", ""),
                "unzip_dir": getattr(self.instance, "_unzip_dir", None)}

    def call_close(self) -> None:
        instance, self.instance = self.instance, None
        self.states.clear()
        if instance is not None:
            instance.close()

    def call_reusable(self) -> bool:
        return bool(self.instance.reusable)

    def call_messages(self) -> tuple[list, list | None, dict | None]:
        """What the instance logged at Warning or worse: the last few, and (where the log is
        counted: fmu_log.FmuLog) the first ones and the counts per level."""
        kept = getattr(self.instance, "messages", ())
        return list(kept), getattr(kept, "first", None), getattr(kept, "counts", None)

    def call_step_function(self) -> str:
        return self.instance.step_function

    def call_failure(self, function: str, status: int, time: float | None, variable: str | None) -> tuple:
        return encode_error(self.instance.failure(function, status, time, variable))

    def call_error(self) -> tuple:
        error, self.error = self.error, None
        return encode_error(error if error is not None else RuntimeError("no error kept"))

    def call_stepper(self) -> None:
        self.step = self.instance.stepper()

    def call_bind(self, index: int, role: str, kind: str, names: list[str], order: int, code: str, length: int,
                  offset: int | None) -> None:
        """Bind the instance's prebound call of `role` on a region of the block at `offset` (of
        `length` values of struct `code`), or (offset None: String, Binary, a full block) on a buffer
        of its own, whose values cross as a call (slow_read, slow_write)."""
        if offset is not None:
            target: Any = (C_TYPE_OF_CODE[code] * length).from_buffer(self.block, offset)
        else:
            own: Any = (TypedBuffer(kind, length) if kind == "Binary" else (ctypes.c_char_p * length)()
                        if kind == "String" else (C_TYPE_OF_CODE[code] * length)())
            target = own.slice(0, length) if kind == "Binary" else own
            self.slow[index] = (kind, own)
        instance = self.instance
        call = (instance.reader(kind, names, target) if role == "reader" else
                instance.writer(kind, names, target) if role == "writer" else
                instance.derivative_reader(names, order, target) if role == "derivative_reader" else
                instance.derivative_writer(names, order, target))
        if index == len(self.ops):
            self.ops.append(call)
        else:
            self.ops[index] = call

    def call_slow_read(self, index: int) -> tuple[int, list]:
        status = self.ops[index]()
        kind, own = self.slow[index]
        if kind == "Binary":
            return status, [own.get_bytes(k) for k in range(own.size)]
        return status, list(own)

    def call_slow_write(self, index: int, values: list) -> int:
        kind, own = self.slow[index]
        for k, value in enumerate(values):
            if kind == "Binary":
                own.set_bytes(k, value)
            else:
                own[k] = value
        return self.ops[index]()


def _count_log(instance: Any) -> None:
    """Count what the instance logs, as the master counts an instance of its own process."""
    try:
        from .fmu_log import counted
    except ImportError:  # pragma: no cover - a master without log counting
        return
    counted(instance)


def _detach(parent: int) -> None:
    """Die with the parent, leave Ctrl-C and SIGTERM to it."""
    for signum in (signal.SIGINT, signal.SIGTERM):
        signal.signal(signum, signal.SIG_IGN)
    signal.pthread_sigmask(signal.SIG_UNBLOCK, {signal.SIGINT, signal.SIGTERM})  # blocked since birth
    if sys.platform.startswith("linux"):
        ctypes.CDLL(None, use_errno=True).prctl(_PR_SET_PDEATHSIG, signal.SIGKILL, 0, 0, 0)
    if os.getppid() != parent:  # the parent died before prctl took effect
        os._exit(1)


def main(argv: list[str]) -> int:
    parent, connection_fd, memory_fd, size = (int(a) for a in argv)
    _detach(parent)
    block = mmap.mmap(memory_fd, size)
    os.close(memory_fd)
    connection = socket.socket(fileno=connection_fd)
    os.set_inheritable(connection_fd, False)  # not into processes an FMU may start
    Worker(connection, block).serve()
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
