"""What every executor shares."""

from __future__ import annotations

from dataclasses import dataclass

DEFAULT_RETRIES = 2


@dataclass(frozen=True)
class WorkerLost:
    """The job's worker process died on every attempt (killed, out of memory, a crash)."""

    message: str
