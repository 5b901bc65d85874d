"""A local pool of worker processes (spawned: no inherited FMU or thread state).

When a worker dies the pool is broken; it is recreated and the unfinished jobs resubmitted. A job
is charged an attempt only if it had started when the pool broke (a marker file per running job).
Workers ignore Ctrl-C (the parent decides: it stops them and keeps what finished) and die with
their parent, also when the parent is killed outright.
"""

from __future__ import annotations

import ctypes
import multiprocessing
import os
import signal
import sys
import tempfile
from collections import Counter
from collections.abc import Callable, Iterator, Mapping
from concurrent.futures import ProcessPoolExecutor, as_completed
from concurrent.futures.process import BrokenProcessPool
from contextlib import contextmanager
from pathlib import Path
from typing import Any

from .base import DEFAULT_RETRIES, WorkerLost

_PR_SET_PDEATHSIG = 1


def _worker_start(parent: int, scratch: str) -> None:
    """Runs first in every worker: die with the parent, leave Ctrl-C to it, and keep temporary
    files (unzipped FMUs) in the parent's scratch folder, which the parent removes however the
    worker ends."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.pthread_sigmask(signal.SIG_UNBLOCK, {signal.SIGINT})  # blocked since birth: see _spawning
    tempfile.tempdir = scratch
    if sys.platform.startswith("linux"):
        libc = ctypes.CDLL(None, use_errno=True)
        libc.prctl(_PR_SET_PDEATHSIG, signal.SIGKILL, 0, 0, 0)
    if os.getppid() != parent:  # the parent died before prctl took effect
        os._exit(1)


class LocalPoolExecutor:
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
        with tempfile.TemporaryDirectory(prefix="sweep-") as scratch:
            markers = Path(scratch) / "running"
            markers.mkdir()
            while pending:
                finished = yield from self._one_pool(fn, pending, markers, scratch)
                for key in finished:
                    del pending[key]
                fruitless = 0 if finished else fruitless + 1
                for marker in markers.iterdir():  # jobs that were running when the pool broke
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

    def _one_pool(self, fn, pending: dict[str, Any], markers: Path, scratch: str):
        """Run `pending` on a fresh pool until done or broken; yields results, returns their keys."""
        finished: list[str] = []
        pool = ProcessPoolExecutor(max_workers=min(self.workers, len(pending)), mp_context=self._context,
                                   initializer=_worker_start, initargs=(os.getpid(), scratch))
        interrupted = False
        try:
            with _spawning():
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
        except BaseException:  # Ctrl-C or the consumer stopped: do not wait for running variants
            interrupted = True
            raise
        finally:
            if interrupted:
                _stop_workers(pool)
            pool.shutdown(wait=True, cancel_futures=True)


@contextmanager
def _spawning():
    """While the pool starts its workers, Ctrl-C is held back (blocked, not lost): the workers
    inherit the blocked signal, so a Ctrl-C while a new interpreter starts up cannot kill it with
    a traceback before _worker_start has told it to ignore Ctrl-C. The parent gets it right after."""
    signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT})
    try:
        yield
    finally:
        signal.pthread_sigmask(signal.SIG_UNBLOCK, {signal.SIGINT})


def _stop_workers(pool: ProcessPoolExecutor) -> None:
    for process in list((getattr(pool, "_processes", None) or {}).values()):  # the pool's own workers only
        process.terminate()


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
