"""Where sweep variants run: in this process, on a local process pool, or on a Dask cluster.

Every executor is a context manager whose `map_unordered(fn, jobs)` calls a picklable module-level
`fn` on each value of the dict `jobs` and yields `(key, outcome)` as the calls finish. The outcome
is fn's return value, or a `WorkerLost` when the worker process running the job died more than
`retries` times. An exception raised by fn itself propagates (fn is expected to catch what is the
job's own failure and return it).
"""

from collections.abc import Mapping
from pathlib import Path

from .base import DEFAULT_RETRIES, WorkerLost
from .local_pool import LocalPoolExecutor
from .serial import SerialExecutor

__all__ = ["DEFAULT_RETRIES", "LocalPoolExecutor", "SerialExecutor", "WorkerLost", "executor_for"]


def executor_for(workers: int | None, dask: str | None, files: Mapping[str, Path], retries: int = DEFAULT_RETRIES):
    """Dask at `dask` (shipping `files`, digest -> path), else in this process for workers == 1,
    else a local pool of `workers` processes (None: all cores)."""
    if dask:
        from .dask import DaskExecutor

        return DaskExecutor(dask, files, retries=retries)
    if workers == 1:
        return SerialExecutor()
    return LocalPoolExecutor(workers, retries=retries)
