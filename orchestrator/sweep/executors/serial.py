"""Jobs one after another in this process (`--workers 1`)."""

from __future__ import annotations

from collections.abc import Callable, Iterator, Mapping
from typing import Any


class SerialExecutor:
    def __enter__(self) -> SerialExecutor:
        return self

    def __exit__(self, *exc) -> None:
        pass

    def map_unordered(self, fn: Callable, jobs: Mapping[str, Any]) -> Iterator[tuple[str, Any]]:
        for key, job in jobs.items():
            yield key, fn(job)
