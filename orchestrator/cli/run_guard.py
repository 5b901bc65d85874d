"""A run that ends when told to, even with an FMU stuck inside a call.

Python runs its signal handlers in the main thread, between bytecodes: never while the main thread
is inside a ctypes call, so an FMU looping in fmi2DoStep would make Ctrl-C and SIGTERM wait for
ever. So `RunGuard.run(work)` runs the master where it always ran, on the main thread, and a
watchdog thread beside it: Python's C-level signal handler, which runs whatever the main thread
is doing, writes the signal's number into the wakeup pipe (signal.set_wakeup_fd) the watchdog
waits on (ctypes releases the GIL around every foreign call, so the watchdog runs meanwhile).

- a first SIGINT/SIGTERM raises the stop flag the master checks between FMU calls (the main
  thread's handler, signals.stop_signals_as_flag, as before); the master then returns its rows so
  far and they are written. If the run has not ended GRACE s after the signal, it cannot end by
  itself: the watchdog reads where the main thread is (run_guard_where: "plant is stuck in
  fmi2DoStep at t = 0.3 s"), has the rows recorded so far written (`on_stuck`), says so in one
  line and ends the process (os._exit, the main thread left inside the FMU). A second signal
  ends the process at once.
- `timeout` (`--timeout`) for the whole run: at the limit the stop flag goes up and the run ends
  as it would after a signal, with its own line and TIMED_OUT as exit code.
- `call_timeout` for one FMU call (the `[experiment]` key; 60 s by default): the watchdog looks at
  the main thread now and then; an innermost frame that has stayed at the same instruction for
  longer than that is a call that has not returned (no store on the per-step path: a look costs
  microseconds, once a second at most). It ends the run the same way.
- an FMU that calls exit() inside a call (run_guard_exit): the rows and one line, exit code 1.

While the result files are being written (`writing`), the run is not ended under them: the
writing goes on (a second signal still ends the process at once).

Why a watchdog beside the master rather than the master on a worker thread while the main thread
waits: the FMUs keep being called from the thread that loaded them, the main thread, as in
every other host (an FMU may keep thread-local state, or attach a JVM to its first thread); and
the run's own path gains nothing: no hand-over between threads on the way in or out (each a
wake-up the scheduler of a busy machine may delay by milliseconds). The cost: a thread started
(~0.1 ms), a pipe, the main thread never waiting for the watchdog.
"""

from __future__ import annotations

import dataclasses
import math
import os
import select
import signal
import sys
import threading
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager, suppress
from typing import TYPE_CHECKING, Any, TypeVar

from ..errors import Interrupted, OrchestratorError, SimulationStopped, one_line
from ..signals import STOP_SIGNALS, stop_signals_as_flag
from . import run_guard_exit

if TYPE_CHECKING:
    from .run_guard_where import Where

T = TypeVar("T")

GRACE = 0.75  # s a run has to end by itself after a stop signal or its timeout (the promise: 1 s)
LOOK = 1.0  # s between looks at the main thread, at most (call_timeout)
TIMED_OUT = 124  # exit code of a run ended by --timeout or call_timeout (as GNU timeout's)
INTERRUPTED = 1  # exit code of a run ended by Ctrl-C or SIGTERM
TIMEOUT_MARK = -1  # in the stop flag: the run's timeout, not a signal


class RunEnded(OrchestratorError):
    """A run that a time limit (or the guard) ended: one line and its exit code (cli.main)."""

    def __init__(self, message: str, exit_code: int, outcome: SimulationStopped | None = None):
        super().__init__(message)
        self.exit_code = exit_code
        self.outcome = outcome  # what result.json says of it, where the run wrote none


class RunGuard:
    """`run(work)` with a watchdog, ended as the module docstring says. `on_stuck(stop, rows)`
    writes the rows so far (`rows`: a Result, or None where the run had recorded none yet or wrote
    them already) and returns what to add to the line ("wrote the 3 rows computed")."""

    def __init__(self, timeout: float | None, call_timeout: float | None,
                 on_stuck: Callable[[SimulationStopped, Any], str]):
        self.timeout, self.call_timeout, self.on_stuck = timeout, call_timeout, on_stuck
        self.partial: Callable[[SimulationStopped], Any] | None = None  # the master's rows so far
        self.flag: list[int] = []
        self.reason: str | None = None  # "interrupted" or "timeout", once the run is told to end
        self._writing = False
        self._finished = False  # the run returned (or raised)
        self._pipe = -1  # the wakeup pipe's end that signals (and the run's end) write to
        self._ending = threading.Lock()  # one ending: the watchdog's or an exit() handler's
        self._stop_signals = 0

    # ---- what the master and the writer tell the guard ------------------------------------
    def recording(self, build: Callable[[SimulationStopped], Any]) -> None:
        """The master's `watch`: how to build the rows recorded so far."""
        self.partial = build

    def writing(self, write: Callable[[Any], None]) -> Callable[[Any], None]:
        """`write`, during which the run is not ended under it."""
        def guarded(result) -> None:
            self._writing = True
            try:
                write(result)
            finally:
                self._writing = False
        return guarded

    # ---- the run -----------------------------------------------------------------------------
    def run(self, work: Callable[[], T]) -> T:
        if threading.current_thread() is not threading.main_thread():  # no signals arrive here
            return work()
        wakeup, self._pipe = os.pipe()
        os.set_blocking(self._pipe, False)
        try:
            with stop_signals_as_flag() as flag, _woken_by(self._pipe), run_guard_exit.armed(self._exited):
                self.flag = flag
                threading.Thread(target=self._watch, args=(wakeup,), name="orchestrator-watchdog",
                                 daemon=True).start()
                try:
                    return work()
                finally:
                    self._finished = True
                    with suppress(OSError):
                        os.write(self._pipe, b"\0")  # done: the watchdog ends
                    with self._ending:  # a watchdog ending the run ends the process: it goes first
                        pass
        finally:
            os.close(self._pipe)

    def _watch(self, wakeup: int) -> None:
        try:
            ending = self._wait(wakeup)
        finally:
            os.close(wakeup)
        if ending is not None and self._ending.acquire(blocking=False):
            if self._finished:  # the run ended just now after all
                self._ending.release()
                return
            try:
                ended = self._end(*ending)
                line, code = f"error: {one_line(ended)}", ended.exit_code
            except BaseException as exc:  # noqa: BLE001 - a bug here must not leave the run running for ever
                line, code = f"error: the run could not be ended cleanly ({type(exc).__name__}: {one_line(exc)})", 70
            _exit(line, code)

    def _wait(self, wakeup: int) -> tuple[str, Where, bool] | None:
        """Until the run is done (None), or why and where it must be ended, and whether it is
        inside a call (else busy in Python code that does not look at the stop flag)."""
        now = time.monotonic()
        run_end = now + self.timeout if self.timeout else math.inf
        self.reason = "interrupted" if self.flag else None  # a signal before the run
        grace_end = now + GRACE if self.reason else math.inf
        looks = _Looks(threading.main_thread(), self.call_timeout)
        told = looks.innermost()  # where the main thread was when it was told to end
        while True:
            until = min(grace_end, run_end if self.reason is None else math.inf, looks.next)
            ready, _, _ = select.select([wakeup], [], [], max(0.0, until - now) if until < math.inf else None)
            now = time.monotonic()
            if ready:
                received = os.read(wakeup, 64)
                if not received or 0 in received:
                    return None
                if self._signals(received) and grace_end == math.inf:
                    self.reason, grace_end, told = self.reason or "interrupted", now + GRACE, looks.innermost()
            if self.reason is None and now >= run_end:
                self.reason, grace_end, told = "timeout", now + GRACE, looks.innermost()
                self.flag.append(TIMEOUT_MARK)
            if now >= grace_end:
                if not self._writing:
                    return self.reason or "interrupted", _where(threading.main_thread()), looks.innermost() == told
                grace_end = now + GRACE  # the rows are being written: after that
            if now >= looks.next and not self._writing and looks.stuck(now):
                return "call-timeout", _where(threading.main_thread()), True

    def _signals(self, received: bytes) -> bool:
        """Whether `received` (signal numbers) holds a stop signal; a second one ends the process."""
        stops = [signum for signum in received if signum in STOP_SIGNALS]
        self._stop_signals += len(stops)
        if self._stop_signals > 1:  # the main thread's handler does the same where it runs
            _exit("error: interrupted again: aborting now", INTERRUPTED, tidy=False)
        return bool(stops)

    # ---- ending a run that cannot end by itself ----------------------------------------------
    def _end(self, reason: str, where: Where, in_call: bool = True, status: int | None = None) -> RunEnded:
        if not in_call:  # busy in Python code: no FMU is stuck
            from .run_guard_where import busy_in

            where = dataclasses.replace(where, instance=None, time=None, function=busy_in(threading.main_thread()))
        stop = self.stop(reason, where, status)
        rows = None
        if self.partial is not None:
            try:
                rows = self.partial(stop)
            except Exception:  # noqa: BLE001 - the rows cannot be had: the line says nothing was kept
                rows = None
        try:
            written = self.on_stuck(stop, rows)
        except OrchestratorError as exc:  # the process ends all the same: the line says why nothing was kept
            written = f"the rows could not be written: {one_line(exc)}"
        code = TIMED_OUT if reason in ("timeout", "call-timeout") else INTERRUPTED
        return RunEnded(f"{stop}; {written}", code)

    def stop(self, reason: str, where: Where, status: int | None = None) -> SimulationStopped:
        """The stop of a run ended for `reason` (interrupted, timeout, call-timeout, exit), its
        FMU `where` it is (a stuck one: it cannot be interrupted in-process)."""
        who, call = where.who, where.call()
        busy = f"busy in {where.function}" if where.function else "busy"
        if reason == "interrupted":
            message = f"{who} is stuck {call} and cannot be interrupted in-process" if where.instance else \
                f"the run did not end within {GRACE:g} s of the signal ({busy}, where it does not look for one)"
        elif reason == "timeout":
            message = f"the run reached --timeout {self.timeout:g} s and " + (
                f"{who} is stuck {call} (it cannot be interrupted in-process)" if where.instance else
                f"did not end within {GRACE:g} s ({busy}, where it does not look at the time)")
        elif reason == "call-timeout":
            message = f"{who} has been {call} for more than call_timeout = {self.call_timeout:g} s"
        else:
            message = f"{who} called exit({status}) {call}"
        return SimulationStopped(message, time=where.time if where.time is not None else math.nan, status=reason,
                                 instance=where.instance)

    def _exited(self, status: int) -> None:
        """The C library is ending the process (an FMU called exit()): the rows so far and one line."""
        if not self._ending.acquire(timeout=5):  # the watchdog is ending the run: let it
            time.sleep(5)
            return
        ended = self._end("exit", _where(None), status=status)
        print(f"error: {one_line(ended)}", file=sys.stderr, flush=True)

    def signalled(self) -> bool:
        """Whether a stop signal arrived (the timeout is none)."""
        return any(signum > 0 for signum in self.flag)

    def timed_out_error(self, exc: BaseException) -> BaseException:
        """An error the master raised because of the timeout (Interrupted during set-up), as the timeout's."""
        if self.reason != "timeout" or not isinstance(exc, Interrupted):
            return exc
        message = f"the run reached --timeout {self.timeout:g} s before its first step"
        return RunEnded(f"{message}; nothing was computed", TIMED_OUT,
                        outcome=SimulationStopped(message, time=math.nan, status="timeout"))

    def timed_out(self, stop: SimulationStopped | None) -> SimulationStopped | None:
        """A stop the master returned because of the timeout, as the timeout's own."""
        if stop is None or self.reason != "timeout" or stop.status != "interrupted":
            return stop
        return SimulationStopped(f"the run reached --timeout {self.timeout:g} s at t = {stop.time:g} s", time=stop.time,
                                 status="timeout", instance=stop.instance)


@contextmanager
def _woken_by(pipe: int) -> Iterator[None]:
    """Within the block, every signal Python catches writes its number into `pipe`."""
    previous = signal.set_wakeup_fd(pipe, warn_on_full_buffer=False)
    try:
        yield
    finally:
        signal.set_wakeup_fd(previous)


def _exit(line: str, code: int, tidy: bool = True) -> None:
    """End the process from the watchdog: the line, the atexit handlers (temporary folders) unless
    not `tidy`, the buffered output, os._exit (the main thread is inside an FMU)."""
    os.write(sys.stderr.fileno(), (line + "\n").encode("utf-8", errors="replace"))
    if tidy:
        import atexit

        with suppress(Exception):
            atexit._run_exitfuncs()
    with suppress(Exception):
        sys.stdout.flush()
        sys.stderr.flush()
    os._exit(code)


def _where(thread: threading.Thread | None) -> Where:
    from .run_guard_where import where_in  # only for a run that cannot end by itself

    return where_in(thread)


class _Looks:
    """Looks at the main thread's innermost frame: stuck when it stayed at one instruction for longer
    than the call timeout (a frame object held keeps its identity: no other frame can take it)."""

    def __init__(self, thread: threading.Thread | None, limit: float | None):
        self.thread, self.limit = thread, limit
        self.every = min(LOOK, limit / 4) if limit else math.inf
        self.next = time.monotonic() + self.every
        self.frame: Any = None
        self.instruction = -1
        self.since = 0.0

    def innermost(self) -> tuple[Any, int]:
        """The main thread's innermost frame and its instruction (the frame is held: it keeps its identity)."""
        ident = self.thread.ident if self.thread is not None else None
        frame = sys._current_frames().get(ident) if ident is not None else None
        return frame, frame.f_lasti if frame is not None else -1

    def stuck(self, now: float) -> bool:
        self.next = now + self.every
        frame, instruction = self.innermost()
        if frame is None or frame is not self.frame or instruction != self.instruction:
            self.frame, self.instruction, self.since = frame, instruction, now
            return False
        return self.limit is not None and now - self.since >= self.limit
