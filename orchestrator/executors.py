"""Where sweep variants run: in this process, on a local process pool, or on a Dask cluster.

Every executor is a context manager whose `map_unordered(fn, jobs)` calls a picklable module-level
`fn` on each value of the dict `jobs` and yields `(key, outcome)` as the calls finish. The outcome
is fn's return value, or a `WorkerLost` when the worker process running the job died more than
`retries` times. An exception raised by fn itself propagates (fn is expected to catch what is the
job's own failure and return it).

Dask is optional: `distributed` is imported only by DaskExecutor. FMUs reach Dask workers that
share no file system with the client as bytes, once per worker (a worker plugin), and are cached
there by content hash; `shipped_file(digest)` is the worker-side lookup.
"""

from __future__ import annotations

import logging
import multiprocessing
import os
import tempfile
import uuid
from collections import Counter
from collections.abc import Callable, Iterator, Mapping
from concurrent.futures import ProcessPoolExecutor, as_completed
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from .errors import UserError

DEFAULT_RETRIES = 2


@dataclass(frozen=True)
class WorkerLost:
    """The job's worker process died on every attempt (killed, out of memory, a crash)."""

    message: str


class SerialExecutor:
    """Runs the jobs one after another in this process (`--workers 1`)."""

    def __enter__(self) -> SerialExecutor:
        return self

    def __exit__(self, *exc) -> None:
        pass

    def map_unordered(self, fn: Callable, jobs: Mapping[str, Any]) -> Iterator[tuple[str, Any]]:
        for key, job in jobs.items():
            yield key, fn(job)


class LocalPoolExecutor:
    """A local pool of worker processes (spawned: no inherited FMU or thread state). When a worker
    dies the pool is broken; it is recreated and the unfinished jobs resubmitted. A job is charged
    an attempt only if it had started when the pool broke (a marker file per running job)."""

    def __init__(self, workers: int | None = None, retries: int = DEFAULT_RETRIES, start_method: str = "spawn"):
        self.workers = workers or os.cpu_count() or 1
        self.retries = retries
        self._context = multiprocessing.get_context(start_method)

    def __enter__(self) -> LocalPoolExecutor:
        return self

    def __exit__(self, *exc) -> None:
        pass

    def map_unordered(self, fn: Callable, jobs: Mapping[str, Any]) -> Iterator[tuple[str, Any]]:
        pending = dict(jobs)
        attempts: Counter[str] = Counter()
        fruitless = 0  # broken pools in a row that finished nothing (e.g. workers dying at start-up)
        with tempfile.TemporaryDirectory(prefix="sweep-running-") as markers:
            while pending:
                finished = yield from self._one_pool(fn, pending, Path(markers))
                for key in finished:
                    del pending[key]
                fruitless = 0 if finished else fruitless + 1
                for marker in Path(markers).iterdir():  # jobs that were running when the pool broke
                    key = _key_of_marker(marker.name)
                    marker.unlink()
                    attempts[key] += 1
                    if key in pending and attempts[key] > self.retries:
                        del pending[key]
                        yield key, WorkerLost(f"worker process died {attempts[key]} times running this variant")
                if pending and fruitless > self.retries:
                    for key in list(pending):
                        del pending[key]
                        yield key, WorkerLost(f"worker processes died {fruitless} times in a row before finishing "
                                              "any variant")

    def _one_pool(self, fn, pending: dict[str, Any], markers: Path):
        """Run `pending` on a fresh pool until done or broken; yields results, returns their keys."""
        finished: list[str] = []
        pool = ProcessPoolExecutor(max_workers=min(self.workers, len(pending)), mp_context=self._context)
        try:
            futures = {pool.submit(_run_marked, fn, markers, key, job): key for key, job in pending.items()}
            for future in as_completed(futures):
                if isinstance(future.exception(), BrokenProcessPool):
                    break
                finished.append(futures[future])
                yield futures[future], future.result()
            else:
                return finished
            # broken: keep what other workers finished before the break, retry the rest
            for future, key in futures.items():
                if key not in finished and future.done() and future.exception() is None:
                    finished.append(key)
                    yield key, future.result()
            return finished
        finally:
            pool.shutdown(wait=True, cancel_futures=True)


def _marker_name(key: str) -> str:
    return key.encode().hex()


def _key_of_marker(name: str) -> str:
    return bytes.fromhex(name).decode()


def _run_marked(fn: Callable, markers: Path, key: str, job: Any) -> Any:
    marker = markers / _marker_name(key)
    marker.touch()
    try:
        return fn(job)
    finally:  # only a worker that dies mid-job leaves its marker behind
        marker.unlink(missing_ok=True)


class DaskExecutor:
    """Runs the jobs on a Dask cluster: `address` is a scheduler (tcp://host:8786) or "local:N" for
    a LocalCluster of N single-threaded worker processes. `files` (digest -> path) are shipped to
    every worker, including workers that join or restart later. The scheduler reschedules the
    tasks of a dead worker; `retries` bounds how often (for a LocalCluster we start; an existing
    cluster keeps its own `distributed.scheduler.allowed-failures`). Workers need this package and
    the FMUs' Python imports installed; start them with one thread each (`dask worker --nthreads 1`):
    pythonfmu slaves of one process share one interpreter, so threads add no speed."""

    def __init__(self, address: str, files: Mapping[str, Path] | None = None, retries: int = DEFAULT_RETRIES):
        self.address = address
        self.files = dict(files or {})
        self.retries = retries
        self._cluster = self._client = None

    def __enter__(self) -> DaskExecutor:
        distributed = _import_distributed()
        from .dask_plugin import ShippedFiles

        try:
            self._client = self._connect(distributed)
            self._client.register_plugin(ShippedFiles({digest: (Path(path).name, Path(path).read_bytes())
                                                       for digest, path in self.files.items()}))
        except BaseException:
            self.__exit__(None, None, None)
            raise
        return self

    def _connect(self, distributed):
        if self.address.startswith("local:"):
            import dask

            with dask.config.set({"distributed.scheduler.allowed-failures": self.retries}):
                self._cluster = distributed.LocalCluster(
                    n_workers=_local_worker_count(self.address), threads_per_worker=1, processes=True,
                    dashboard_address=None, silence_logs=logging.ERROR)
            return distributed.Client(self._cluster)
        try:
            return distributed.Client(self.address, timeout="20s")
        except ValueError as exc:  # not an address: no scheme or port
            raise UserError(f"--dask {self.address}: {exc}; expected tcp://host:port or local:N") from None
        except OSError as exc:  # nobody answers there
            raise UserError(f"--dask {self.address}: cannot reach the cluster: {exc}") from None

    def __exit__(self, *exc) -> None:
        if self._client is not None:
            self._client.close()
        if self._cluster is not None:
            self._cluster.close()
        self._client = self._cluster = None

    def map_unordered(self, fn: Callable, jobs: Mapping[str, Any]) -> Iterator[tuple[str, Any]]:
        from distributed import as_completed as dask_as_completed
        from distributed.scheduler import KilledWorker

        run_id = uuid.uuid4().hex[:8]
        keys = list(jobs)
        futures = self._client.map(fn, [jobs[k] for k in keys], key=[f"variant-{run_id}-{k}" for k in keys],
                                   retries=self.retries, pure=False)
        key_of = {future.key: key for future, key in zip(futures, keys, strict=True)}
        try:
            for future in dask_as_completed(futures):
                try:
                    outcome = future.result()
                except KilledWorker as exc:
                    outcome = WorkerLost(f"worker process died running this variant ({exc})")
                yield key_of[future.key], outcome
        finally:
            self._client.cancel(futures)


def _import_distributed():
    try:
        import distributed
    except ImportError:
        raise UserError("--dask needs the optional Dask extra: pip install -e '.[dask]'") from None
    return distributed


def _local_worker_count(address: str) -> int:
    count = address.removeprefix("local:")
    if not count.isdigit() or int(count) < 1:
        raise UserError(f"--dask {address}: expected local:N with N >= 1 worker processes")
    return int(count)


def shipped_file_cache() -> Path:
    """Where a worker keeps shipped files: one folder per content digest, under the temp dir."""
    return Path(tempfile.gettempdir()) / "orchestrator-shipped-files"


def shipped_file(digest: str) -> Path:
    """The worker-local copy of a shipped file, by its content digest."""
    folder = shipped_file_cache() / digest
    names = [p for p in folder.iterdir() if not p.name.startswith(".")] if folder.is_dir() else []
    if len(names) != 1:
        raise FileNotFoundError(f"file {digest[:12]} was not shipped to this worker")
    return names[0]


def store_shipped_file(digest: str, name: str, data: bytes) -> None:
    folder = shipped_file_cache() / digest
    target = folder / name
    if target.is_file():
        return
    folder.mkdir(parents=True, exist_ok=True)
    fd, temporary = tempfile.mkstemp(dir=folder, prefix=".part-")
    with os.fdopen(fd, "wb") as handle:
        handle.write(data)
    os.replace(temporary, target)  # atomic: concurrent workers on one host never see half a file
