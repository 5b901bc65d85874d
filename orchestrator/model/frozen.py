"""A read-only mapping that pickles (sweep jobs carry scenarios to worker processes)."""

from __future__ import annotations

from collections.abc import Iterator, Mapping
from typing import Any


class FrozenMap(Mapping):
    """An insertion-ordered mapping without setters; equal to a dict with the same items."""

    __slots__ = ("_data",)

    def __init__(self, data: Mapping | None = None):
        self._data = dict(data or {})

    def __getitem__(self, key) -> Any:
        return self._data[key]

    def __iter__(self) -> Iterator:
        return iter(self._data)

    def __len__(self) -> int:
        return len(self._data)

    def __repr__(self) -> str:
        return repr(self._data)

    def __reduce__(self):
        return FrozenMap, (self._data,)

    def replaced(self, changes: Mapping) -> FrozenMap:
        """A copy with `changes` applied (new keys go last)."""
        return FrozenMap({**self._data, **changes})
