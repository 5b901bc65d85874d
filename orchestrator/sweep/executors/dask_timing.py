"""What a Dask worker tells the sweep about the variants it is running, for the time limit: each
task notes its key and start here (a module of the worker process), and the sweep asks every worker
for them (Client.run, which the worker answers from its event loop, also while the task's thread is
inside an FMU call: ctypes releases the GIL)."""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import Any

_running: dict[str, float] = {}  # task key -> time.time() at its start, in this worker process


def run_timed(fn: Callable, key: str, job: Any) -> Any:
    _running[key] = time.time()
    try:
        return fn(job)
    finally:
        _running.pop(key, None)


def running_since() -> dict[str, float]:
    return dict(_running)
