"""What a run produces: the Result table, and its files (result.csv, result.mat, result.json, plot)."""

from .result import EndedBy, Result, read_csv

__all__ = ["EndedBy", "Result", "read_csv"]
