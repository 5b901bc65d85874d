"""What every executor shares."""

from __future__ import annotations

from dataclasses import dataclass

DEFAULT_RETRIES = 2
WORKER_DIED, TIMED_OUT = "worker-died", "timed-out"  # WorkerLost.cause


@dataclass(frozen=True)
class WorkerLost:
    """The job's worker process died (killed, out of memory, a crash) on every attempt, or ran
    past the time limit (`limit`, s) and was killed. A failure of the variant that a rerun would
    repeat: it is cached as such (sweep.cache), with its message."""

    message: str
    cause: str = WORKER_DIED
    limit: float | None = None  # the time limit, for cause TIMED_OUT


def worker_died(times: int, how: str, where: str = "alone") -> WorkerLost:
    """`how`: the signal's name ("SIGSEGV") or "exit status 0"."""
    return WorkerLost(f"worker process died {times} times running this variant ({where}: {how})")


def timed_out(limit: float) -> WorkerLost:
    return WorkerLost(f"the variant ran longer than its time limit of {limit:g} s: its worker process was killed",
                      TIMED_OUT, limit)
