"""FMU log messages, routed to the instance that logged them.

fmpy's C proxy (it formats the variadic message) keeps ONE Python logger per process in a static
variable, which any addLoggerProxy call re-points. So one logger that lives as long as the process
serves every instance, routes each message by the componentEnvironment the instance was given,
and is re-armed before each instantiation (other code may have re-pointed it). A per-instance
logger would dangle once freed and corrupt the heap much later.
"""

from __future__ import annotations

import ctypes
import itertools
from collections import deque

from fmpy import calloc, free
from fmpy.fmi2 import (
    fmi2CallbackAllocateMemoryTYPE,
    fmi2CallbackFreeMemoryTYPE,
    fmi2CallbackFunctions,
    fmi2CallbackLoggerTYPE,
)
from fmpy.logging import addLoggerProxy

from .status import Status

_SINKS: dict[int, deque] = {}
_sink_ids = itertools.count(1)


def _log_to_sink(environment, _instance, status, _category, message) -> None:
    sink = _SINKS.get(environment or 0)
    if sink is not None and status >= Status.WARNING:
        sink.append((status, message.decode("utf-8", errors="replace").strip()))


_SINK_LOGGER = fmi2CallbackLoggerTYPE(_log_to_sink)
_ALLOCATE = fmi2CallbackAllocateMemoryTYPE(calloc)
_FREE = fmi2CallbackFreeMemoryTYPE(free)


def arm_log_proxy():
    """Point fmpy's process-wide C proxy at our logger; returns the proxy function."""
    probe = fmi2CallbackFunctions()
    probe.logger = _SINK_LOGGER
    addLoggerProxy(ctypes.byref(probe))  # sets the static logger; probe.logger becomes the proxy
    return probe.logger


def logging_callbacks(sink: deque) -> fmi2CallbackFunctions:
    """FMI callbacks whose messages at Warning or worse land in `sink` as (status, text); any
    fmpy host may use them. Release with release_logging_callbacks."""
    sink_id = next(_sink_ids)
    _SINKS[sink_id] = sink
    callbacks = fmi2CallbackFunctions()
    callbacks.logger = arm_log_proxy()
    callbacks.allocateMemory, callbacks.freeMemory = _ALLOCATE, _FREE
    callbacks.componentEnvironment = sink_id
    return callbacks


def release_logging_callbacks(callbacks: fmi2CallbackFunctions) -> None:
    _SINKS.pop(callbacks.componentEnvironment or 0, None)
