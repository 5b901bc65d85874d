"""The prebound calls of an IsolatedInstance (fmi.isolated): the per-step path.

A writer copies its values into its region of the shared block and queues its call; the step sends
the queue, the step and the reads the master made right after the last step as one batch; a
reader is served from that batch where nothing else was called on the instance since the step,
else runs in a batch of its own (with the queue). Each returns the status of its FMI call, as the
in-process calls do; a worker that died makes them return fmi2Fatal (the instance's failure()
then says how it died).
"""

from __future__ import annotations

import ctypes
from collections.abc import Callable
from typing import Any

from .isolated_protocol import MAX_OPS, NO_SET_PRIOR, STEP
from .isolated_values import slow_reader, slow_writer
from .status import Status

_FATAL = int(Status.FATAL)
_MAX_PENDING = MAX_OPS - 24  # queued writes, leaving room for the step and its reads
_MAX_LEARNED = 16
_memmove = ctypes.memmove


class Batch:
    """What the prebound calls of one instance share between two round trips."""

    __slots__ = ("pending", "learned", "fresh", "stepped", "late")

    def __init__(self) -> None:
        self.pending: list[int] = []  # writers queued (their values are in the block already)
        self.learned: list[int] = []  # readers the master called right after a step: sent with the next
        self.fresh: dict[int, int] | None = None  # reader -> status, of those run with the last step
        self.stepped = False  # nothing but reads since the last step
        self.late: str | None = None  # the FMI call of a queued write that failed, for failure()

    def reset(self) -> None:
        self.pending.clear()
        self.learned.clear()
        self.fresh, self.stepped, self.late = None, False, None


def reading(instance: Any, index: int, offset: int, buffer) -> Callable[[], int]:
    """A reader: from the last step's batch where it ran there, else a batch of its own (with
    the queued writes); called right after a step, it runs with the next step from then on."""
    link, batch, views = instance._link, instance._batch, instance._views
    assert link is not None
    size = ctypes.sizeof(buffer)
    region = (ctypes.c_char * size).from_buffer(link.block, offset)  # keeps the block mapped
    source, target = ctypes.addressof(region), ctypes.addressof(buffer)
    codes, status, exchange, queue = views.codes, views.status, instance._exchange, instance._queue

    def read() -> int:
        fresh = batch.fresh
        if fresh is not None and (found := fresh.get(index)) is not None:
            _memmove(target, source, size)
            return found
        n = queue()
        codes[n] = index
        stopped = exchange(n + 1)
        if stopped < n:  # the worker died (-1), or a queued write failed
            if stopped >= 0:
                batch.late = instance._op_names[codes[stopped]]
            return _FATAL if stopped < 0 else status[stopped]
        if batch.stepped and index not in batch.learned and len(batch.learned) < _MAX_LEARNED:
            batch.learned.append(index)
        _memmove(target, source, size)
        return status[n]

    read.region = region  # type: ignore[attr-defined]
    return read


def writing(instance: Any, index: int, offset: int, buffer) -> Callable[[], int]:
    """A writer: its values into the block now, the call queued for the next batch."""
    link, batch = instance._link, instance._batch
    assert link is not None
    size = ctypes.sizeof(buffer)
    region = (ctypes.c_char * size).from_buffer(link.block, offset)
    source, target = ctypes.addressof(buffer), ctypes.addressof(region)
    pending = batch.pending

    def write() -> int:
        _memmove(target, source, size)
        if not pending or pending[-1] != index:
            pending.append(index)
        batch.fresh, batch.stepped = None, False
        if len(pending) >= _MAX_PENDING:
            return flush_queue(instance)
        return 0

    write.region = region  # type: ignore[attr-defined]
    return write


def flush_queue(instance: Any) -> int:
    """Run a full queue of writes, as a prebound call: the status of the first that failed."""
    n = instance._queue()
    stopped = instance._exchange(n)
    if 0 <= stopped < n:
        instance._batch.late = instance._op_names[instance._views.codes[stopped]]
        return instance._views.status[stopped]
    return _FATAL if stopped < 0 else 0


def slow(instance: Any, index: int, kind: str, buffer, writes: bool) -> Callable[[], int]:
    """A reader or writer of String or Binary values (or of a block that is full): a call each."""
    return (slow_writer if writes else slow_reader)(instance, index, kind, buffer)


def stepper(instance: Any) -> Callable[[float, float, Any], int]:
    """The step as a batch: the queued writes, the step, the reads learned after earlier steps."""
    instance._call("stepper")
    instance.step_function = instance._static_step
    views, batch, exchange, queue = instance._views, instance._batch, instance._exchange, instance._queue
    control, times, codes, status = views.control, views.times, views.codes, views.status

    def step(t: float, h: float, no_set_prior: Any) -> int:
        n = queue()
        codes[n] = STEP
        learned = batch.learned
        k = n + 1
        for op in learned:
            codes[k] = op
            k += 1
        times[0], times[1] = t, h
        control[NO_SET_PRIOR] = 1 if no_set_prior else 0
        batch.fresh, batch.stepped = None, False
        stopped = exchange(k)
        if stopped == k:
            batch.fresh = {op: status[n + 1 + j] for j, op in enumerate(learned)} if learned else None
            batch.stepped, instance.time = True, t + h
            return status[n]
        return step_stopped(instance, stopped, n, t, h)

    return step


def step_stopped(instance: Any, stopped: int, n: int, t: float, h: float) -> int:
    """A step batch that stopped at op `stopped` (-1: the worker died): a queued write, the
    step (its function fetched: events have their own) or a read after it failed."""
    views, batch = instance._views, instance._batch
    if stopped < 0:
        return _FATAL
    if stopped < n:
        batch.late = instance.step_function = instance._op_names[views.codes[stopped]]
        return views.status[stopped]
    if stopped == n:
        instance.step_function = instance._call("step_function", function=instance._static_step)
        return views.status[n]
    batch.fresh = {batch.learned[j]: views.status[n + 1 + j] for j in range(stopped - n)}
    batch.stepped, instance.time = True, t + h
    return views.status[n]
