"""What a run produces: the Result table, and its files (CSV, plot)."""

from .result import Result, read_csv

__all__ = ["Result", "read_csv"]
