"""What a run produces: the Result table, and its files (CSV, plot)."""

from .result import EndedBy, Result, read_csv

__all__ = ["EndedBy", "Result", "read_csv"]
