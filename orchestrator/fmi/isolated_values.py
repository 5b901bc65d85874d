"""The prebound calls of an IsolatedInstance whose values cannot live in shared memory: String and
Binary values (pointers into the worker's memory), and calls bound when the block was full. Each
call crosses as a call of the worker (slow_read, slow_write) with the values as Python objects."""

from __future__ import annotations

import ctypes
from collections.abc import Callable
from typing import Any

from .buffers import BINARY_POINTER
from .isolated_protocol import FmuProcessDied
from .status import Status


def slow_reader(instance: Any, index: int, kind: str, buffer: Any) -> Callable[[], int]:
    """Read into `buffer` (a ctypes array, or a BinarySlice for Binary) what the worker's call read."""
    kept: list[Any] = []  # the bytes a Binary buffer points into, until the next read
    function = instance._op_names[index]

    def read() -> int:
        try:
            status, values = instance._call("slow_read", index, function=function)
        except FmuProcessDied:
            return int(Status.FATAL)
        if kind == "Binary":
            kept[:] = [(ctypes.c_uint8 * len(v)).from_buffer_copy(v) if v else None for v in values]
            for k, copy in enumerate(kept):
                buffer.sizes[k] = 0 if copy is None else len(values[k])
                buffer.values[k] = ctypes.cast(copy, BINARY_POINTER) if copy is not None else None
        else:
            for k, value in enumerate(values):
                buffer[k] = value
        return status

    return read


def slow_writer(instance: Any, index: int, kind: str, buffer: Any) -> Callable[[], int]:
    """Send the values of `buffer` for the worker's call to set."""
    function = instance._op_names[index]

    def write() -> int:
        if kind == "Binary":
            values: list[Any] = [ctypes.string_at(buffer.values[k], buffer.sizes[k])
                                 if buffer.values[k] and buffer.sizes[k] else b"" for k in range(len(buffer.values))]
        else:
            values = list(buffer)
        try:
            return instance._call("slow_write", index, values, function=function)
        except FmuProcessDied:
            return int(Status.FATAL)

    return write
