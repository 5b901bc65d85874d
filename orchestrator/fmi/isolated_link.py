"""The parent's end of an isolated instance's wire (fmi.isolated_protocol): the worker process,
its shared-memory block and socket, one batch or call at a time, and how the worker ended.

Every wait for the worker is bounded. The socket's receive timeout is a slice of SLICE s: a call
that returns within it (every step of a usual FMU) costs two syscalls and nothing else; a longer
one looks, once a slice, at the call timeout (then the worker is killed) and at the run's stop
flag (signals.stop_signals_as_flag: Ctrl-C, SIGTERM, the run's --timeout), after which the call has
GRACE s to return before its worker is killed. Each slice's recv is a frame of its own: to a
watcher of frames (run_guard) the parent is never stuck inside a call. recv is called through
ctypes: Python's own retries a call that a signal interrupted, without saying so.
"""

from __future__ import annotations

import contextlib
import ctypes
import errno
import mmap
import os
import pickle
import signal
import socket
import struct
import subprocess
import sys
import tempfile
from pathlib import Path
from typing import Any

from .isolated_protocol import CALL, DATA_OFFSET, FAST, LENGTH, QUIT, READY, Views, death_of, decode_error, frame

GRACE = 0.25  # s a call may still take after the run was told to stop, before its worker is killed
SLICE = 0.1  # s: the receive timeout, between looks at the call timeout and the stop flag
START_ALLOWANCE = 60.0  # s the worker's start may take (a Python process importing fmpy)
STOPPED = "was stopped while in the call (Ctrl-C, SIGTERM or the run's --timeout): its process was killed"
_STOP_SIGNALS = {signal.SIGINT, signal.SIGTERM}
_libc = ctypes.CDLL(None, use_errno=True)
_recv = _libc.recv
_recv.argtypes = [ctypes.c_int, ctypes.c_void_p, ctypes.c_size_t, ctypes.c_int]
_recv.restype = ctypes.c_ssize_t
_ROOT = str(Path(__file__).resolve().parents[2])  # the folder holding the orchestrator package


class WorkerDied(Exception):  # noqa: N818 - an event, as StopIteration
    """The worker ended, or was ended, inside a call; `why` says how (fmi.isolated_protocol.death_of);
    `status`: "interrupted" (the run was told to stop), "timeout" (call_timeout), or None (it died)."""

    def __init__(self, why: str, status: str | None = None):
        super().__init__(why)
        self.why, self.status = why, status


class Link:
    """A worker process, started by `start`; `death` is None while it lives."""

    def __init__(self, label: str, timeout: float, size: int):
        self.label, self.timeout, self.size = label, timeout, size
        self.death: WorkerDied | None = None
        self.process: subprocess.Popen | None = None
        self._byte = ctypes.create_string_buffer(1)
        self._byte_address = ctypes.addressof(self._byte)
        self._next = DATA_OFFSET  # the block's free space for value regions

    def start(self) -> None:
        parent, child = socket.socketpair(socket.AF_UNIX, socket.SOCK_STREAM)
        memory = _shared_memory(self.label, self.size)
        try:
            self.block = mmap.mmap(memory, self.size)
            self.views = Views(self.block)
            env = dict(os.environ, TMPDIR=tempfile.gettempdir(),
                       PYTHONPATH=os.pathsep.join(filter(None, (_ROOT, os.environ.get("PYTHONPATH")))))
            # born with Ctrl-C and SIGTERM blocked, until it ignores them: a terminal's Ctrl-C reaches
            # the whole process group, and the parent decides
            blocked = signal.pthread_sigmask(signal.SIG_BLOCK, _STOP_SIGNALS)
            try:
                self.process = subprocess.Popen(
                    [sys.executable, "-m", "orchestrator.fmi.isolated_worker", str(os.getpid()), str(child.fileno()),
                     str(memory), str(self.size)], pass_fds=(child.fileno(), memory), stdin=subprocess.DEVNULL,
                    env=env)
            finally:
                signal.pthread_sigmask(signal.SIG_SETMASK, blocked)
        finally:
            child.close()
            os.close(memory)
        self.connection = parent
        self.fd = parent.fileno()
        parent.setsockopt(socket.SOL_SOCKET, socket.SO_RCVTIMEO, struct.pack("ll", 0, int(SLICE * 1e6)))
        try:
            ready = self._take(1, START_ALLOWANCE - self.timeout)  # Python started, fmpy imported
        except WorkerDied:
            raise OSError(f"it ended before it was ready (exit code {self.process.returncode})") from None
        if ready != READY:
            self.kill(WorkerDied("said something else than that it was ready"))
            raise OSError("it did not start as a worker")

    @property
    def alive(self) -> bool:
        return self.death is None and self.process is not None and self.process.poll() is None

    def allocate(self, size: int) -> int | None:
        """The offset of a new region of `size` bytes in the block, or None when it is full."""
        offset = self._next
        if offset + size > self.size:
            return None
        self._next = offset + (size + 15) // 16 * 16
        return offset

    # ---- one batch, one call ------------------------------------------------------------------
    def fast(self) -> None:
        """Run the batch the control block holds (the per-step path: two syscalls)."""
        if self.death is not None:
            raise self.death
        try:
            os.write(self.fd, FAST)
        except OSError:
            self._lost()
        received = _recv(self.fd, self._byte_address, 1, 0)
        if received != 1:
            self._await(self._byte_address, 1, received)

    def call(self, method: str, *args: Any, allowance: float = 0.0) -> Any:
        """The worker's answer to `method(*args)`; raises what the worker raised, or WorkerDied.
        `allowance`: seconds the call may take beyond the call timeout."""
        if self.death is not None:
            raise self.death
        try:
            self.connection.sendall(frame(CALL, (method, args)))
        except OSError:
            self._lost()
        header = self._take(1 + LENGTH.size, allowance)
        ok, value = pickle.loads(self._take(LENGTH.unpack(header[1:])[0], allowance))
        if not ok:
            raise decode_error(value)
        return value

    def _take(self, size: int, allowance: float) -> bytes:
        data = bytearray(size)
        if size:
            self._await(ctypes.addressof((ctypes.c_char * size).from_buffer(data)), size, None, allowance)
        return bytes(data)

    def _await(self, address: int, size: int, first: int | None = None, allowance: float = 0.0) -> None:
        """Receive `size` bytes at `address`; `first`: what a first recv of them returned."""
        got, waited, stopping = 0, 0.0, -1.0  # stopping: when the stop flag was first seen
        try:
            while True:
                received = _slice(self.fd, address + got, size - got) if first is None else first
                first = None
                if received > 0:
                    got += received
                    if got == size:
                        return
                    continue
                if received == 0 or ctypes.get_errno() not in (errno.EINTR, errno.EAGAIN, errno.EWOULDBLOCK):
                    self._lost()
                waited += SLICE if ctypes.get_errno() != errno.EINTR else 0.0
                if stopping < 0 and _stop_requested():
                    stopping = waited
                if stopping >= 0 and waited - stopping >= GRACE:
                    self.kill(WorkerDied(STOPPED, "interrupted"))
                elif waited >= self.timeout + allowance:
                    why = f"did not return within {self.timeout:g} s: its process was killed"
                    self.kill(WorkerDied(why, "timeout"))
                if self.death is not None:
                    raise self.death
        except WorkerDied:
            raise
        except BaseException:  # KeyboardInterrupt from a handler that raises: the call cannot finish
            self.kill(WorkerDied(STOPPED, "interrupted"))
            raise

    # ---- the end ------------------------------------------------------------------------------
    def _lost(self) -> None:
        """The connection closed: the worker died (or is dying); its exit status says how."""
        assert self.process is not None
        try:
            code = self.process.wait(timeout=5)
        except subprocess.TimeoutExpired:  # alive, but it closed the connection
            self.process.kill()
            self.process.wait()
            code = None
        self.death = WorkerDied(death_of(code))
        raise self.death

    def kill(self, death: WorkerDied) -> None:
        if self.process is not None and self.process.poll() is None:
            self.process.kill()
            self.process.wait()
        if self.death is None:
            self.death = death

    def quit(self) -> None:
        """End a worker that has closed its instance (or kill it if it does not end)."""
        if self.process is None:
            return
        if self.death is None:
            with contextlib.suppress(OSError):
                os.write(self.fd, QUIT)
            try:
                self.process.wait(timeout=5)
            except subprocess.TimeoutExpired:
                self.kill(WorkerDied("did not end when asked"))
        self.connection.close()


def _slice(fd: int, address: int, size: int) -> int:
    """One recv of at most SLICE s (a frame of its own: see the module's docstring)."""
    return _recv(fd, address, size, 0)


def _stop_requested() -> bool:
    from ..signals import stop_requested  # signals is light, but not needed before a call waits

    return stop_requested()


def _shared_memory(label: str, size: int) -> int:
    """A file descriptor of `size` bytes that both processes map (memfd where there is one)."""
    if hasattr(os, "memfd_create"):
        memory = os.memfd_create(f"fmu-{label}"[:200])
    else:  # pragma: no cover - not Linux
        with tempfile.TemporaryFile() as file:
            memory = os.dup(file.fileno())
    os.ftruncate(memory, size)
    return memory
