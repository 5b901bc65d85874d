"""What an FMU logged during a run that succeeded: counted, and kept for result.json.

An instance keeps the last few messages it logged at Warning or worse (`messages`, a bounded
deque: the "why" of a failure). A run that succeeds shows none of them, so `counted(instance)`
gives the instance a `FmuLog` in its place: the same bounded deque for the failure's "why", and
besides it the number of messages per level and the first FIRST of them, whole. The FMI layer's
log routes deliver into the deque object the instance registered, so the FmuLog takes its place
there too (found by identity); an instance whose log goes elsewhere keeps its deque, and its
summary counts only what that deque still holds.
"""

from __future__ import annotations

from collections import deque
from typing import Any

FIRST = 100  # messages kept whole per instance for result.json; the rest are counted
LEVELS = {1: "warning", 2: "discard", 3: "error", 4: "fatal"}  # FMI status -> the level's name


class FmuLog(deque):
    """A deque of (status, text) that also counts what it was given, and keeps the first FIRST."""

    def __init__(self, kept=(), maxlen: int | None = None):
        super().__init__((), maxlen)
        self.first: list[tuple[int, str]] = []
        self.counts: dict[int, int] = {}
        for item in kept:
            self.append(item)

    def append(self, item: tuple[int, str]) -> None:  # type: ignore[override]
        super().append(item)
        status = item[0]
        self.counts[status] = self.counts.get(status, 0) + 1
        if len(self.first) < FIRST:
            self.first.append(item)

    def clear(self) -> None:
        super().clear()
        self.first.clear()
        self.counts.clear()


def counted(instance: Any) -> None:
    """Give `instance` a FmuLog where its log routes deliver (nothing if it has one, or its deque
    is not found in a route)."""
    kept = getattr(instance, "messages", None)
    if not isinstance(kept, deque) or isinstance(kept, FmuLog):
        return
    from . import log_routing, log_routing3

    log = None
    for sinks in (log_routing._SINKS, log_routing3._SINKS):
        for key, sink in list(sinks.items()):
            if sink is kept:
                log = log or FmuLog(kept, kept.maxlen)
                sinks[key] = log
    if log is not None:
        instance.messages = log


def summary(instance: Any) -> dict | None:
    """What the instance logged this run, for result.json: {count, per level, first: [{level,
    text}], left_out}; None if nothing."""
    kept = getattr(instance, "messages", None)
    if not kept:
        return None
    if isinstance(kept, FmuLog):
        first, counts = kept.first, kept.counts
    else:
        first, counts = list(kept), {}
        for status, _ in first:
            counts[status] = counts.get(status, 0) + 1
    total = sum(counts.values())
    found: dict[str, Any] = {"count": total}
    found.update({LEVELS.get(status, str(status)) + "s": n for status, n in sorted(counts.items())})
    found["first"] = [{"level": LEVELS.get(status, str(status)), "text": text} for status, text in first]
    found["left_out"] = total - len(first)
    return found


def counts_line(name: str, log: dict) -> str:
    """'plant logged 12 warnings; result.json has them' (the levels it logged at, worst first)."""
    parts = [f"{log[key]} {key[:-1] if log[key] == 1 else key}" for key in ("fatals", "errors", "discards", "warnings")
             if log.get(key)]
    what = " and ".join([", ".join(parts[:-1]), parts[-1]] if len(parts) > 1 else parts)
    where = "result.json has them" if log["left_out"] == 0 else f"result.json has the first {len(log['first'])}"
    return f"{name} logged {what}; {where}"
