"""An FMU that calls exit() inside a call must not end the run with its exit code and no files.

exit() in an FMU's code ends the process through the C library: Python's own exit handling never
runs, so neither does anything of the run's. A C-level exit handler (the C library's on_exit,
else atexit, registered through ctypes) calls back into Python: while a run is armed
(`armed(handler)`), it calls `handler(status)`, which writes the rows so far and one line, and
then ends the process with EXIT_CODE, whatever the handler managed.

The handler is registered once per process and cannot be removed: when the interpreter is
finalized (a normal exit through Python) the C library would call it into a dead interpreter.
So only a process that ends by os._exit (the `orchestrator` script, cli.entry) may register it:
`enable()` says it does, and `registered` tells cli.entry to end that way. Elsewhere (a test or a
library calling cli.main) arming is a no-op.
"""

from __future__ import annotations

import contextlib
import os
import sys
from collections.abc import Callable, Iterator

EXIT_CODE = 1  # an FMU's failure (README: exit codes)

_enabled = False  # this process ends by os._exit (cli.entry)
registered = False  # the C handler is registered: the process must end by os._exit
_handler: Callable[[int], None] | None = None
_callbacks: list = []  # the ctypes callbacks, alive as long as the process


def enable() -> None:
    """This process ends by os._exit: arming may register the C handler (cli.entry calls it)."""
    global _enabled
    _enabled = True


@contextlib.contextmanager
def armed(handler: Callable[[int], None]) -> Iterator[bool]:
    """Within the block, an exit() anywhere in the process calls `handler(status)` and ends the
    process with EXIT_CODE; yields whether that is so (False: not enabled or no C hook)."""
    global _handler
    if not (_enabled and _register()):
        yield False
        return
    _handler = handler
    try:
        yield True
    finally:
        _handler = None


def _register() -> bool:
    global registered
    if registered:
        return True
    import ctypes  # here: cli.entry imports this module before it handles Ctrl-C

    try:
        libc = ctypes.CDLL(None)
    except OSError:
        return False
    on_exit = ctypes.CFUNCTYPE(None, ctypes.c_int, ctypes.c_void_p)  # void (*)(int status, void *arg)
    at_exit = ctypes.CFUNCTYPE(None)  # void (*)(void)
    for name, kind, callback in (("on_exit", on_exit, _on_exit), ("atexit", at_exit, _at_exit)):
        function = getattr(libc, name, None)  # glibc exports on_exit (atexit is a static stub there)
        if function is None:
            continue
        hook = kind(callback)
        _callbacks.append(hook)
        if function(hook, *([None] if name == "on_exit" else [])) == 0:
            registered = True
            return True
    return False


def _on_exit(status: int, _argument) -> None:
    _exiting(status)


def _at_exit() -> None:
    _exiting(None)


def _exiting(status: int | None) -> None:
    global _handler
    handler, _handler = _handler, None
    if handler is None:  # not during a run: the exit goes on as asked
        return
    try:
        handler(-1 if status is None else status)
    except BaseException:  # noqa: BLE001 - the process ends now whatever happened
        pass
    with contextlib.suppress(Exception):
        sys.stdout.flush()
        sys.stderr.flush()
    os._exit(EXIT_CODE)
