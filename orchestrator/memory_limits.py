"""Whether a run's recorded table fits the memory this process may still take.

The validator refuses a table larger than half the machine's RAM (model.scenario.table_problem).
A process may be allowed far less: an address-space or data limit (`ulimit -v`, `ulimit -d`, a
batch system's). Under such a limit the table's allocation fails with a MemoryError, after the
FMUs were loaded, or the building of the named columns at the end does, losing every row. So
`orchestrator run` compares what the table takes (`table_bytes`: the rows three times over, the
recorder's, the named columns and what writing them takes, and HEADROOM for the rest of the run;
twice was seen to fail under a limit) with what is left under RLIMIT_AS and RLIMIT_DATA before any
FMU is loaded, and again with the real row width before the first step.
"""

from __future__ import annotations

import os

from .errors import UserError

BYTES = 8  # a recorded value: a double
COPIES = 3  # the recorder's rows, the named columns, and writing them
HEADROOM = 64 * 2**20  # what the run allocates besides the table (buffers, the writers' chunks)


def table_bytes(rows: int, width: int) -> int:
    """What a recorded table of `rows` rows of `width` values takes, all told (see the docstring)."""
    return rows * (COPIES * width + 1) * BYTES + HEADROOM


def limit_left() -> tuple[int, str, int] | None:
    """(bytes this process may still allocate, the limit's name, the limit) under the tightest of
    RLIMIT_AS and RLIMIT_DATA; None where neither is set."""
    try:
        import resource
    except ImportError:  # not a POSIX system
        return None
    limits = [(name, soft) for name in ("RLIMIT_AS", "RLIMIT_DATA")
              if (soft := resource.getrlimit(getattr(resource, name))[0]) != resource.RLIM_INFINITY and soft > 0]
    if not limits:
        return None
    sizes = dict(zip(("RLIMIT_AS", "RLIMIT_DATA"), _sizes(), strict=True))
    return min((max(0, soft - sizes[name]), name, soft) for name, soft in limits)


def _sizes() -> tuple[int, int]:
    """(address space, data segment) of this process in bytes (0, 0 where /proc does not say)."""
    try:
        with open("/proc/self/statm", encoding="ascii") as statm:
            fields = statm.read().split()
        page = os.sysconf("SC_PAGE_SIZE")
        return int(fields[0]) * page, int(fields[5]) * page
    except (OSError, ValueError, IndexError):
        return 0, 0


def refuse_short(need: int, what: str) -> None:
    """A UserError (one line) if `need` bytes would not fit under the process's limits."""
    left = limit_left()
    if left is None or need <= left[0]:
        return
    have, name, limit = left
    raise UserError(f"{what} would take {need / 2**20:.4g} MiB, more than the {have / 2**20:.4g} MiB this process "
                    f"may still allocate ({name} {limit / 2**20:.4g} MiB): record fewer variables ([record] "
                    "variables) or fewer rows (a longer [record] interval), or raise the limit")


def refuse_oversized(scenario) -> None:
    """A UserError (one line) if the scenario's recorded table would not fit under the process's limits."""
    exp = scenario.experiment
    every = round(scenario.record_interval / exp.step) if scenario.record_interval else 1
    rows, columns = exp.n_steps // every + 1, len(scenario.recorded_columns())
    refuse_short(table_bytes(rows, columns), f"the recorded table ({rows:.3g} rows of {columns} variables)")
