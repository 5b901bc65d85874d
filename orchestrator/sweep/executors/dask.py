"""Jobs on a Dask cluster: an existing scheduler (tcp://host:8786) or "local:N", a LocalCluster of
N single-threaded worker processes.

The FMUs are shipped to every worker (including workers that join or restart later). The
scheduler reschedules the tasks of a dead worker; `retries` bounds how often (for a LocalCluster
we start; an existing cluster keeps its own `distributed.scheduler.allowed-failures`): a variant
that kills every worker it runs on fails alone ("worker process died N times running this variant
(on Dask: ...)"). With a `timeout`, a variant running longer is cancelled and its worker restarted
by its nanny (dask_timing tells how long each has run); it fails alone, as in the local pool. Workers
need this package and the FMUs' Python imports installed; start them with one thread each
(`dask worker --nthreads 1`): pythonfmu slaves of one process share one interpreter, so threads
add no speed. Dask is optional: `distributed` is imported only here.
"""

from __future__ import annotations

import logging
import re
import shutil
import time
import uuid
from collections.abc import Callable, Iterator, Mapping
from pathlib import Path
from types import ModuleType
from typing import TYPE_CHECKING, Any

from ...errors import UserError
from ...files import process_temporary_dir, remove_left_by_the_dead
from .base import DEFAULT_RETRIES, timed_out, worker_died

if TYPE_CHECKING:  # optional at run time (the `dask` extra)
    from distributed import Client, LocalCluster

SCHEMES = ("tcp", "tls", "inproc", "ucx", "ws", "wss")
_ADDRESS = re.compile(r"^(?:(?P<scheme>[A-Za-z][A-Za-z0-9+.-]*)://)?(?P<host>\[[0-9A-Fa-f:.]+\]|[^:/\s]+)"
                      r"(?::(?P<port>\d{1,5}))?$")
EXPECTED = "expected tcp://host:port or local:N"
POLL = 0.2  # s between looks at the running variants' time (with a timeout)


def check_address(address: str) -> None:
    """Refuse a malformed address before distributed sees it (it can hang on some)."""
    if address.startswith("local:"):
        local_worker_count(address)
        return
    match = _ADDRESS.match(address)
    if match is None:
        raise UserError(f"--dask {address}: not an address; {EXPECTED}")
    if match["scheme"] and match["scheme"] not in SCHEMES:
        raise UserError(f"--dask {address}: unknown address scheme '{match['scheme']}'; {EXPECTED}")
    if not match["port"] or not 0 < int(match["port"]) < 65536:
        raise UserError(f"--dask {address}: missing port number; {EXPECTED}")


def local_worker_count(address: str) -> int:
    count = address.removeprefix("local:")
    if not count.isdigit() or not 1 <= int(count) <= 1024:
        raise UserError(f"--dask {address}: expected local:N with N >= 1 worker processes")
    return int(count)


class DaskExecutor:
    def __init__(self, address: str, files: Mapping[str, Path] | None = None, retries: int = DEFAULT_RETRIES,
                 timeout: float | None = None):
        check_address(address)
        self.address = address
        self.files = dict(files or {})
        self.retries = retries
        self.timeout = timeout  # s a variant may run before it is cancelled and its worker restarted
        self._cluster: LocalCluster | None = None  # the one we started for local:N
        self._client: Client | None = None  # while inside `with`
        self._folder: Path | None = None  # the local cluster's folder

    def __enter__(self) -> DaskExecutor:
        distributed = _import_distributed()
        from .dask_plugin import ShippedFiles

        try:
            self._client = client = self._connect(distributed)
            client.register_plugin(ShippedFiles({digest: (Path(path).name, Path(path).read_bytes())
                                                       for digest, path in self.files.items()}))
        except BaseException:
            self.__exit__(None, None, None)
            raise
        return self

    def _connect(self, distributed: ModuleType) -> Client:
        if self.address.startswith("local:"):
            import dask

            self._folder = process_temporary_dir("orchestrator-dask-")  # the workers' own files
            # one task at a time per worker (one thread): a worker that dies takes no queued task with it
            with dask.config.set({"distributed.scheduler.allowed-failures": self.retries,
                                  "distributed.scheduler.worker-saturation": 1.0,
                                  "temporary-directory": str(self._folder)}):
                self._cluster = distributed.LocalCluster(
                    n_workers=local_worker_count(self.address), threads_per_worker=1, processes=True,
                    dashboard_address=None, silence_logs=logging.CRITICAL,  # failures: our own lines
                    local_directory=str(self._folder))
            return distributed.Client(self._cluster)
        try:
            return distributed.Client(self.address, timeout="20s")
        except (OSError, TimeoutError) as exc:  # nobody answers there
            raise UserError(f"--dask {self.address}: cannot reach the cluster: {exc}") from None
        except ValueError as exc:
            raise UserError(f"--dask {self.address}: {exc}; {EXPECTED}") from None

    def __exit__(self, *exc) -> None:
        if self._client is not None:
            self._client.close()
        if self._cluster is not None:
            self._cluster.close()
            remove_left_by_the_dead()  # what workers killed for a crash or a time limit left
        if self._folder is not None:
            shutil.rmtree(self._folder, ignore_errors=True)
        self._client = self._cluster = self._folder = None

    def map_unordered(self, fn: Callable, jobs: Mapping[str, Any]) -> Iterator[tuple[str, Any]]:
        from distributed import as_completed as dask_as_completed

        from .dask_timing import run_timed

        client = self._client
        assert client is not None, "map_unordered runs inside `with DaskExecutor(...)`"
        run_id = uuid.uuid4().hex[:8]
        keys = list(jobs)
        task_keys = [f"variant-{run_id}-{k}" for k in keys]
        futures = client.map(run_timed, [fn] * len(keys), task_keys, [jobs[k] for k in keys], key=task_keys,
                             retries=self.retries, pure=False)
        key_of = {future.key: key for future, key in zip(futures, keys, strict=True)}
        reported: set[str] = set()
        try:
            completed = dask_as_completed(futures)
            while not completed.is_empty():
                batch = completed.next_batch(block=self.timeout is None)
                for future in batch:
                    if future.key not in reported:
                        reported.add(future.key)
                        yield key_of[future.key], _outcome(future)
                if self.timeout is not None and not batch:
                    for task in self._kill_overdue(client, {f.key: f for f in futures if f.key not in reported}):
                        reported.add(task)
                        yield key_of[task], timed_out(self.timeout)
                    time.sleep(POLL)
        finally:
            client.cancel(futures)

    def _kill_overdue(self, client: Client, waiting: dict) -> list[str]:
        """Cancel the tasks running longer than the time limit and restart their workers (through
        their nannies: a worker inside an FMU call cannot stop otherwise)."""
        from .dask_timing import running_since

        assert self.timeout is not None
        now, overdue, workers = time.time(), [], []
        for worker, running in client.run(running_since, on_error="return").items():
            late = [key for key, started in (running if isinstance(running, dict) else {}).items()
                    if key in waiting and now - started > self.timeout]
            if late:
                overdue += late
                workers.append(worker)
        if overdue:
            client.cancel([waiting[key] for key in overdue])
            client.restart_workers(workers, raise_for_error=False)
        return overdue


def _outcome(future) -> Any:
    from distributed.scheduler import KilledWorker

    try:
        return future.result()
    except KilledWorker as exc:
        last = getattr(getattr(exc, "last_worker", None), "address", "?")
        return worker_died(getattr(exc, "allowed_failures", 0) + 1, f"the last time on {last}", where="on Dask")


def _import_distributed() -> ModuleType:
    try:
        import distributed
    except ImportError:
        raise UserError("--dask needs the optional Dask extra: pip install -e '.[dask]'") from None
    return distributed
