"""Where sweep variants run: in this process, on a local process pool, or on a Dask cluster.

Every executor is a context manager whose `map_unordered(fn, jobs)` calls a picklable module-level
`fn` on each value of the dict `jobs` and yields `(key, outcome)` as the calls finish. The outcome
is fn's return value, or a `WorkerLost` when the worker process running the job died more than
`retries` times or the job ran past the time limit (the local pool and Dask). An exception raised
by fn itself propagates (fn is expected to catch what is the job's own failure and return it).
"""

import sys
from collections.abc import Mapping
from pathlib import Path

from .base import DEFAULT_RETRIES, WorkerLost
from .local_pool import LocalPoolExecutor
from .serial import SerialExecutor

__all__ = ["DEFAULT_RETRIES", "LocalPoolExecutor", "SerialExecutor", "WorkerLost", "executor_for"]


def executor_for(workers: int | None, dask: str | None, files: Mapping[str, Path], retries: int = DEFAULT_RETRIES,
                 timeout: float | None = None, isolate: bool = False):
    """Dask at `dask` (shipping `files`, digest -> path), else in this process for workers == 1
    (unless `isolate` or a `timeout`: a pool of one worker process, forked from this one where
    that is safe, so that it runs the variants as this process would), else a local pool of
    `workers` spawned processes (None: all cores). `timeout`: s a job may run before its worker
    is killed."""
    if dask:
        from .dask import DaskExecutor

        return DaskExecutor(dask, files, retries=retries, timeout=timeout)
    if workers == 1 and not isolate and timeout is None:
        return SerialExecutor()
    if workers == 1 and sys.platform.startswith("linux"):  # forked: as in this process, but apart from it
        return LocalPoolExecutor(1, retries=retries, start_method="fork", timeout=timeout)
    return LocalPoolExecutor(workers, retries=retries, timeout=timeout)
