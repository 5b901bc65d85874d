"""Value buffers that FMI calls read from and write into, with a numpy view for the master."""

from __future__ import annotations

import ctypes

import numpy as np


class RealBuffer:
    """`size` doubles: `.values` for FMI calls (and fast item access), `.array` a numpy view."""

    def __init__(self, size: int):
        self.size = size
        self.values = (ctypes.c_double * max(1, size))()
        self.array = np.frombuffer(self.values, dtype=np.float64)[:size]

    def slice(self, offset: int, count: int):
        """A view of `count` values from `offset`, for an FMI call that fills part of the buffer."""
        return (ctypes.c_double * count).from_buffer(self.values, offset * 8)
