"""FMI 2.0 status codes (fmi2Status)."""

from __future__ import annotations

from enum import IntEnum


class Status(IntEnum):
    OK = 0
    WARNING = 1  # the last status that lets a run go on
    DISCARD = 2
    ERROR = 3
    FATAL = 4
    PENDING = 5

    @property
    def fmi_name(self) -> str:
        return "fmi2" + self.name.capitalize()


def status_name(status: int) -> str:
    """fmi2OK, fmi2Discard, ... for a returned status; illegal values are named as such."""
    try:
        return Status(status).fmi_name
    except ValueError:
        return f"illegal status {status}"
