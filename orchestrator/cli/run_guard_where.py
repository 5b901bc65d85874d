"""Where a thread that runs FMUs is, read from its Python frames: which instance, in which FMI call,
at what time. For the lines of a run that cannot end by itself (orchestrator.run_guard): an FMU
stuck in a call, or one that calls exit() inside it.

Nothing on the per-step path records where the master is (a store per FMU call would cost more
than some calls take): the frames already say it. While a thread is inside an FMU call (a ctypes
call, which releases the GIL), its innermost Python frame is the one making the call, and stays
that frame at that instruction until the call returns; the frames around it hold the instance
(a local `instance` or `self` that is one) and the step's `t`.
"""

from __future__ import annotations

import re
import sys
import threading
from dataclasses import dataclass
from types import FrameType

DEPTH = 60  # frames looked at from the innermost one outwards (a Python FMU's own come first)
_GUARD = re.compile(r"run_guard\w*\.py$")
_LITERAL = re.compile(r"\b(fmi[23][A-Z]\w+)")  # a call by name: self._raw["fmi2SetupExperiment"](...)
# words of the calling line -> the FMI function, by the instance's FMI version (2, 3)
_WORDS = (("do_step", None), ("stepper", None), ("instantiate", ("fmi2Instantiate", "fmi3InstantiateCoSimulation")),
          ("TERMINATE", ("fmi2Terminate", "fmi3Terminate")), ("_free", ("fmi2FreeInstance", "fmi3FreeInstance")),
          ("enter_initialization_mode", ("fmi2EnterInitializationMode", "fmi3EnterInitializationMode")),
          ("exit_initialization_mode", ("fmi2ExitInitializationMode", "fmi3ExitInitializationMode")),
          ("set_values", ("fmi2SetReal", "fmi3SetFloat64")), ("feed", ("fmi2SetReal", "fmi3SetFloat64")),
          ("read", ("fmi2GetReal", "fmi3GetFloat64")), ("get_state", ("fmi2GetFMUstate", "fmi3GetFMUState")),
          ("set_state", ("fmi2SetFMUstate", "fmi3SetFMUState")), ("reset", ("fmi2Reset", "fmi3Reset")))


@dataclass(frozen=True)
class Where:
    instance: str | None = None  # the instance's name
    function: str | None = None  # the FMI function (or what the master was doing)
    time: float | None = None  # the step's start (or the instance's time)

    def call(self) -> str:
        """Of 'plant is stuck in fmi2DoStep at t = 0.3 s': 'in fmi2DoStep at t = 0.3 s'."""
        place = f"in {self.function}" if self.function else "in a call" if self.instance else "in its own code"
        return place + (f" at t = {self.time:g} s" if self.time is not None else "")

    @property
    def who(self) -> str:
        """Of 'plant is stuck ...': 'plant' (the master itself: 'the run')."""
        return self.instance or "the run"


def where_in(thread: threading.Thread | None) -> Where:
    """Where `thread` (None: this one) is now."""
    frame = sys._getframe(1) if thread is None or thread.ident is None else sys._current_frames().get(thread.ident)
    return where_from(frame)


def busy_in(thread: threading.Thread) -> str | None:
    """The Python function `thread` is running now, as 'push (extrapolation.py:108)'."""
    frame = sys._current_frames().get(thread.ident) if thread.ident is not None else None
    if frame is None:
        return None
    return f"{frame.f_code.co_name} ({frame.f_code.co_filename.rsplit('/', 1)[-1]}:{frame.f_lineno})"


def where_from(frame: FrameType | None) -> Where:
    frames: list[FrameType] = []
    while frame is not None and len(frames) < DEPTH:
        if frames or not _GUARD.search(frame.f_code.co_filename):  # the guard's own frames (an exit() handler's)
            frames.append(frame)
        frame = frame.f_back
    found = next(((k, i) for k, f in enumerate(frames) if (i := _instance_in(f)) is not None), None)
    if found is None:
        return Where(function=_function(frames[:3], None))
    k, instance = found
    t = frames[k].f_locals.get("t")
    time = t if isinstance(t, float) else instance.time if isinstance(instance.time, float) else None
    return Where(instance.name, _function(frames[:k + 1], instance), time)


def _instance_in(frame: FrameType):
    """The FMU instance a frame works on (a local `instance`, `inst` or `self` that is one), or None."""
    local = frame.f_locals
    for name in ("instance", "inst", "self"):
        candidate = local.get(name)
        if candidate is not None and hasattr(candidate, "step_function") and isinstance(
                getattr(candidate, "name", None), str):
            return candidate
    return None


def _function(frames: list[FrameType], instance) -> str | None:
    """The FMI function `frames` (the innermost ones, up to the one holding the instance) are
    calling: fmpy's `fname`, a function named in the innermost or the holder's calling line, or a
    word of the holder's line (or its name) that says which call it is."""
    for frame in frames:
        name = frame.f_locals.get("fname")
        if isinstance(name, str) and name.startswith("fmi"):
            return name
    if not frames:
        return None
    import linecache  # here: only a run that cannot end by itself needs it

    lines = [(linecache.getline(f.f_code.co_filename, f.f_lineno), f.f_code.co_name) for f in (frames[0], frames[-1])]
    for line, _ in lines:
        if match := _LITERAL.search(line):
            return match.group(1)
    version = 1 if instance is not None and getattr(instance, "step_function", "").startswith("fmi3") else 0
    for line, name in lines[::-1]:
        for word, names in _WORDS:
            if word in line or word == name:
                return getattr(instance, "step_function", None) if names is None else names[version]
    return None
