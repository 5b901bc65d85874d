"""Ctrl-C and SIGTERM, the same way everywhere: the command ends with exit 1 and one line.

While a run holds FMUs or a result is being written, a stop signal only raises a flag that the
code checks at safe points (between FMU calls; after a write has finished), so an FMU call is never
torn and a file is never left half-written. Outside those sections a stop signal raises
KeyboardInterrupt, which the CLI turns into its one line. A second signal while the flag is up
aborts at once (exit 1): the way out of a step that takes too long.

The flag is one per process while such a section is open in the main thread: a section nested in
it shares it (the master's inside `orchestrator run`'s, whose watchdog, orchestrator.cli.run_guard,
raises it at a time limit), and so does a section opened meanwhile in another thread.
"""

from __future__ import annotations

import os
import signal
import sys
import threading
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from types import FrameType

STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM)


_seen: list[int] = []  # stop signals received since stop_signals_raise(), handled or not


def _raise_interrupt(signum: int, frame: FrameType | None) -> None:
    _seen.append(signum)
    if not _in_finalizer(frame):  # there Python would swallow it and print a traceback: check_stop raises it
        raise KeyboardInterrupt


def _in_finalizer(frame: FrameType | None) -> bool:
    """Whether the signal interrupted a __del__ or a finalizer callback (weakref.finalize,
    multiprocessing's Finalize, which the garbage collector may run at any moment)."""
    while frame is not None:
        code = frame.f_code
        if code.co_name == "__del__" or code.co_name == "__call__" and (
                code.co_filename.endswith(("weakref.py", os.path.join("multiprocessing", "util.py")))):
            return True
        frame = frame.f_back
    return False


def stop_signals_raise() -> None:
    """From now on SIGINT and SIGTERM raise KeyboardInterrupt in the main thread, and are
    remembered: a KeyboardInterrupt raised inside a __del__ or a callback is swallowed by Python
    ("Exception ignored in ..."), and check_stop() raises it again at the next safe point."""
    _seen.clear()
    if threading.current_thread() is threading.main_thread():
        for signum in STOP_SIGNALS:
            signal.signal(signum, _raise_interrupt)


def check_stop() -> None:
    """Raise KeyboardInterrupt if a stop signal arrived that may have been swallowed."""
    if _seen:
        raise KeyboardInterrupt


@contextmanager
def stop_signals_as_flag() -> Iterator[list[int]]:
    """Within the block, SIGINT/SIGTERM append to the yielded list instead of raising
    KeyboardInterrupt (which pythonfmu would turn into fmi2Fatal inside an FMU call); a second one
    aborts the process. Outside the main thread (no signals arrive there): the flag of the section
    open in the main thread, if any (else a list no signal reaches)."""
    if threading.current_thread() is not threading.main_thread():
        yield _open[-1] if _open else list(_seen)
        return
    flag = _open[-1] if _open else list(_seen)

    def note(signum: int, frame: FrameType | None) -> None:
        if flag:
            os.write(sys.stderr.fileno(), b"error: interrupted again: aborting now\n")
            os._exit(1)
        flag.append(signum)

    with stop_signals_call(note, flag):
        yield flag


_open: list[list[int]] = []  # the flags of the sections open in the main thread, innermost last


def stop_requested() -> bool:
    """Whether the run was told to stop: the flag of the innermost stop_signals_as_flag section
    open in the main thread (any thread may ask: an isolated FMU's wait, the run's watchdog)."""
    return bool(_open and _open[-1])


@contextmanager
def stop_signals_call(handler: Callable[[int, FrameType | None], None],
                      flag: list[int] | None = None) -> Iterator[list[int]]:
    """Within the block (main thread only), SIGINT/SIGTERM call `handler`; yields `flag`, which
    every stop_signals_as_flag section shares meanwhile (by default one that counts a signal that
    arrived before: the enclosing section's, else the signals seen so far). Only signals that would raise here are
    caught: an ignored or default one (a sweep worker's Ctrl-C and SIGTERM, or SIGTERM in a script
    that did not ask for it) keeps its meaning."""
    if flag is None:
        flag = _open[-1] if _open else list(_seen)
    previous = {signum: signal.signal(signum, handler) for signum in STOP_SIGNALS
                if callable(signal.getsignal(signum))}
    _open.append(flag)
    try:
        yield flag
    finally:
        _open.pop()
        for signum, saved in previous.items():
            signal.signal(signum, saved)
