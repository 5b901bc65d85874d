"""The FMI layer: the only module that touches fmpy.

`read_model_info` inspects an FMU without instantiating it (used by scenario validation).
`FmuInstance` wraps one fmpy FMU2Slave: it unzips, instantiates and frees the FMU, sets typed
values, and hands out prebound raw ctypes calls for the master's per-step path (fmpy's Python
wrappers cost ~1 us per call more than the bare ctypes function). Every failing call raises an
FmiError naming function, status, instance and time.
"""

from __future__ import annotations

import ctypes
import functools
import itertools
import shutil
import tempfile
import zipfile
from collections import deque
from dataclasses import dataclass
from functools import partial
from pathlib import Path
from typing import Any

from fmpy import calloc, extract, free, read_model_description
from fmpy.fmi2 import (
    FMU2Slave,
    fmi2CallbackAllocateMemoryTYPE,
    fmi2CallbackFreeMemoryTYPE,
    fmi2CallbackFunctions,
    fmi2CallbackLoggerTYPE,
)
from fmpy.logging import addLoggerProxy

from .errors import FmiError

STATUS_NAMES = ("fmi2OK", "fmi2Warning", "fmi2Discard", "fmi2Error", "fmi2Fatal", "fmi2Pending")
WARNING = 1  # statuses above this one stop the run


def status_name(status: int) -> str:
    return STATUS_NAMES[status] if 0 <= status < len(STATUS_NAMES) else f"illegal status {status}"


@dataclass(frozen=True)
class Variable:
    name: str
    value_reference: int
    type: str  # "Real", "Integer", "Boolean", "String" or "Enumeration"
    causality: str  # "parameter", "input", "output", "local", ...
    variability: str
    description: str
    start: str | None  # as written in modelDescription.xml


@dataclass(frozen=True)
class ModelInfo:
    """What validation and the master need to know about one FMU file."""

    path: Path
    guid: str
    model_identifier: str
    co_simulation: bool
    variables: dict[str, Variable]
    feedthrough: dict[str, frozenset[str]]  # output -> inputs it depends on directly

    def with_causality(self, *causalities: str) -> list[str]:
        return [v.name for v in self.variables.values() if v.causality in causalities]


class ModelFileError(Exception):
    """The file is not a readable FMI 2.0 FMU; the message says why (for validation)."""


def read_model_info(path: Path) -> ModelInfo:
    """Inspect an FMU file (cached on path, size and modification time)."""
    path = Path(path).resolve()
    if not path.is_file():
        raise ModelFileError("file not found")
    stat = path.stat()
    return _read_model_info(path, stat.st_size, stat.st_mtime_ns)


@functools.lru_cache(maxsize=64)
def _read_model_info(path: Path, _size: int, _mtime_ns: int) -> ModelInfo:
    if not zipfile.is_zipfile(path):
        raise ModelFileError("not an FMU (not a zip archive)")
    with zipfile.ZipFile(path) as archive:
        if "modelDescription.xml" not in archive.namelist():
            raise ModelFileError("not an FMU (no modelDescription.xml in the archive)")
    try:
        md = read_model_description(str(path), validate=False)
    except Exception as exc:  # fmpy raises bare Exceptions for malformed XML
        raise ModelFileError(f"unreadable modelDescription.xml ({exc})") from None
    if not md.fmiVersion.startswith("2."):
        raise ModelFileError(f"FMI version {md.fmiVersion}, not 2.0")
    variables = {
        v.name: Variable(v.name, v.valueReference, v.type, v.causality, v.variability, v.description or "",
                       v.start)
        for v in md.modelVariables
    }
    inputs = frozenset(v.name for v in md.modelVariables if v.causality == "input")
    feedthrough = {}
    for unknown in md.outputs:
        # FMI 2.0: without a `dependencies` attribute an output depends on every input
        deps = unknown.dependencies
        names = inputs if deps is None else frozenset(d.name for d in deps) & inputs
        feedthrough[unknown.variable.name] = names
    cs = md.coSimulation
    return ModelInfo(path, md.guid, cs.modelIdentifier if cs else "", cs is not None, variables, feedthrough)


# FMU log messages. fmpy's C proxy (it formats the variadic message) keeps ONE Python logger per
# process in a static variable, which any addLoggerProxy call re-points. So one logger that lives as
# long as the process serves every instance, routes each message by the componentEnvironment the
# instance was given, and is re-armed before each instantiation (other code may have re-pointed it).
_LOG_SINKS: dict[int, deque] = {}
_sink_ids = itertools.count(1)


def _log_to_sink(environment, _instance, status, _category, message) -> None:
    sink = _LOG_SINKS.get(environment or 0)
    if sink is not None and status >= WARNING:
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
    _LOG_SINKS[sink_id] = sink
    callbacks = fmi2CallbackFunctions()
    callbacks.logger = arm_log_proxy()
    callbacks.allocateMemory, callbacks.freeMemory = _ALLOCATE, _FREE
    callbacks.componentEnvironment = sink_id
    return callbacks


def release_logging_callbacks(callbacks: fmi2CallbackFunctions) -> None:
    _LOG_SINKS.pop(callbacks.componentEnvironment or 0, None)


class FmuInstance:
    """One co-simulation instance. Use as a context manager: the instance and its unzip folder are
    released on exit, whatever happened."""

    def __init__(self, name: str, model: ModelInfo):
        self.name = name
        self.model = model
        self._unzip_dir: str | None = None
        self._slave: FMU2Slave | None = None
        self._instantiated = False
        self._initialized = False
        self._broken = 0  # worst status seen (Error/Fatal forbid terminate; Fatal forbids free)
        self.time: float | None = None  # for error messages
        # what the FMU logged at Warning or worse, the "why" of a failure: (status, text), the last few
        self.messages: deque[tuple[int, str]] = deque(maxlen=20)
        self._callbacks = logging_callbacks(self.messages)

    # ---- life cycle ------------------------------------------------------------------------
    def __enter__(self) -> FmuInstance:
        return self

    def __exit__(self, *exc_info) -> None:
        self.close()

    def open(self, start: float, stop: float) -> None:
        self.time = start
        self._unzip_dir = tempfile.mkdtemp(prefix=f"fmu-{self.name}-")
        try:
            extract(str(self.model.path), unzipdir=self._unzip_dir)
        except (OSError, zipfile.BadZipFile) as exc:  # changed or damaged since validation read it
            raise FmiError("extract", "failed", self.name, None, f"{self.model.path}: {exc}") from None
        try:
            self._slave = FMU2Slave(guid=self.model.guid, unzipDirectory=self._unzip_dir,
                                    modelIdentifier=self.model.model_identifier, instanceName=self.name)
        except Exception as exc:  # fmpy raises bare Exceptions when the binary does not load
            raise FmiError("load", "failed", self.name, None, str(exc)) from None
        self._raw = self._slave._functions  # the bare ctypes functions fmpy loaded (argtypes set)
        try:
            arm_log_proxy()
            self._slave.instantiate(callbacks=self._callbacks, loggingOn=True)
        except Exception as exc:
            raise FmiError("fmi2Instantiate", "failed", self.name, None, str(exc)) from None
        self._instantiated = True
        self._check("fmi2SetupExperiment", self._raw["fmi2SetupExperiment"](
            self._slave.component, 0, 0.0, start, 1, stop))

    def enter_initialization_mode(self) -> None:
        self._check("fmi2EnterInitializationMode", self._raw["fmi2EnterInitializationMode"](self._slave.component))
        self._initialized = True

    def exit_initialization_mode(self) -> None:
        self._check("fmi2ExitInitializationMode", self._raw["fmi2ExitInitializationMode"](self._slave.component))

    def close(self) -> None:
        """Terminate (if allowed), free the instance, delete the unzip folder."""
        try:
            if self._instantiated and self._broken < 4:
                try:
                    if self._initialized and self._broken < 3:
                        self._raw["fmi2Terminate"](self._slave.component)
                finally:
                    self._slave.freeInstance()
        finally:
            self._instantiated = self._initialized = False
            self._slave = None
            release_logging_callbacks(self._callbacks)
            if self._unzip_dir is not None:
                shutil.rmtree(self._unzip_dir, ignore_errors=True)
                self._unzip_dir = None

    # ---- values (set-up path) ---------------------------------------------------------------
    def set_values(self, values: dict[str, Any]) -> None:
        """Set parameters / start values with the setter matching each variable's type."""
        for name, value in values.items():
            var = self.model.variables[name]
            vr = (ctypes.c_uint * 1)(var.value_reference)
            if var.type == "Real":
                status = self._raw["fmi2SetReal"](self._slave.component, vr, 1, (ctypes.c_double * 1)(value))
            elif var.type in ("Integer", "Enumeration"):
                status = self._raw["fmi2SetInteger"](self._slave.component, vr, 1, (ctypes.c_int * 1)(value))
            elif var.type == "Boolean":
                status = self._raw["fmi2SetBoolean"](self._slave.component, vr, 1, (ctypes.c_int * 1)(int(value)))
            else:
                status = self._raw["fmi2SetString"](self._slave.component, vr, 1,
                                                    (ctypes.c_char_p * 1)(str(value).encode()))
            self._check(f"fmi2Set{var.type}", status, variable=name)

    def get_real(self, names: list[str]) -> list[float]:
        vrs = [self.model.variables[n].value_reference for n in names]
        values = (ctypes.c_double * len(vrs))()
        self._check("fmi2GetReal", self._raw["fmi2GetReal"](
            self._slave.component, (ctypes.c_uint * len(vrs))(*vrs), len(vrs), values))
        return list(values)

    # ---- prebound raw calls (per-step path) -----------------------------------------------
    def real_reader(self, names: list[str], buffer) -> partial:
        """A call `() -> status` that reads the Real variables `names` into the ctypes `buffer`."""
        vrs = (ctypes.c_uint * len(names))(*(self.model.variables[n].value_reference for n in names))
        return partial(self._raw["fmi2GetReal"], self._slave.component, vrs, len(names), buffer)

    def real_writer(self, names: list[str], buffer) -> partial:
        """A call `() -> status` that sets the Real variables `names` from the ctypes `buffer`."""
        vrs = (ctypes.c_uint * len(names))(*(self.model.variables[n].value_reference for n in names))
        return partial(self._raw["fmi2SetReal"], self._slave.component, vrs, len(names), buffer)

    def stepper(self) -> partial:
        """A call `(t, h, noSetFMUStatePriorToCurrentPoint) -> status` (fmi2DoStep)."""
        return partial(self._raw["fmi2DoStep"], self._slave.component)

    def failure(self, function: str, status: int, time: float | None, variable: str | None = None) -> FmiError:
        """The typed error for a failed call; remembers the status so that close() obeys FMI."""
        self._broken = max(self._broken, status)
        where = f"{self.name}.{variable}" if variable else self.name
        # the FMU's own words, without the instance name they may start with; where the model
        # explained at fmi2Error, a wrapper's generic fmi2Fatal line adds nothing
        worst_explained = 3 if any(level == 3 for level, _ in self.messages) else 4
        said = [text.removeprefix(f"{self.name}: ") for level, text in self.messages if level <= worst_explained]
        return FmiError(function, status_name(status), where, time, "; ".join(dict.fromkeys(said)))

    def _check(self, function: str, status: int, variable: str | None = None) -> None:
        if status > WARNING:
            raise self.failure(function, status, self.time, variable)
