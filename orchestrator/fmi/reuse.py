"""FMU instances kept between the runs of one process (the variants of a sweep on a worker).

A run takes an instance per component from the pool and gives it back afterwards; the next run
with the same component, FMU file and GUID gets it restarted (fmi2Reset or fmi3Reset, else its
initial FMU state: the instance's `restart`) instead of unzipping, loading and instantiating again. pythonfmu 0.7's
fmi2Reset constructs a new slave object (what fmi2Instantiate does, without importing or loading
anything), so a restarted instance starts exactly as a fresh one. An instance that failed
(fmi2Error or worse), or that can be neither reset nor restored, is freed and replaced by a fresh one.
"""

from __future__ import annotations

import atexit
import os

from ..errors import FmiError
from ..model.fmu import ModelInfo
from . import new_instance
from .protocol import Instance


class InstancePool:
    def __init__(self) -> None:
        self._idle: dict[tuple, Instance] = {}
        self.opened = self.restarted = 0  # fresh instances and restarted ones, for tests and benchmarks

    def acquire(self, name: str, model: ModelInfo, start: float, stop: float) -> Instance:
        """An instance ready for the variables to be set: restarted if one is idle, else fresh;
        set up with `model`'s setup_tolerance (a run's component may set another than the last run's)."""
        key = _key(name, model)
        instance = self._idle.pop(key, None)
        if instance is not None:
            try:
                if instance.restart(start, stop, model.setup_tolerance):
                    self.restarted += 1
                    return instance
            except BaseException:
                instance.close()
                raise
            instance.close()
        instance = new_instance(name, model)
        try:
            instance.open(start, stop, keep_initial_state=True)
        except BaseException:
            instance.close()
            raise
        self.opened += 1
        return instance

    def release(self, instance: Instance) -> None:
        """After a run: keep the instance (terminated) for the next run, or free it if it failed."""
        key = _key(instance.name, instance.model)
        try:
            if instance.reusable and key not in self._idle:
                instance.finish_run()
                self._idle[key] = instance
                return
        except Exception:  # fmi2Terminate failed: this instance is not kept
            pass
        instance.close()

    def close(self) -> None:
        """Free every idle instance (and delete its unzip folder). An isolated instance whose process
        dies while it is freed (FmiError) does not keep the others from being freed: the runs that
        used it are over."""
        while self._idle:
            _, instance = self._idle.popitem()
            try:
                instance.close()
            except FmiError:
                pass


def _key(name: str, model: ModelInfo) -> tuple:
    """A changed FMU file (rebuilt between two sweeps of one process) is never taken for the old one,
    nor an instance of the master's process for an isolated one (or one with another call timeout)."""
    try:
        stat = os.stat(model.path)
        stamp = (stat.st_size, stat.st_mtime_ns, stat.st_ino)
    except OSError:
        stamp = None
    return name, str(model.path), model.guid, stamp, model.isolation, model.call_timeout


_process_pool: InstancePool | None = None


def process_pool() -> InstancePool:
    """This process's pool, freed at exit (an FMU library left loaded at exit can corrupt memory:
    see teardown)."""
    global _process_pool
    if _process_pool is None:
        _process_pool = InstancePool()
        atexit.register(release_process_pool)
    return _process_pool


def release_process_pool() -> None:
    if _process_pool is not None:
        _process_pool.close()
