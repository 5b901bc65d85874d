"""W(s) = k/(1 + T s), the first-order lag of section 4, discretised exactly.

With the input held over a step of length h (zero-order hold, as in co-simulation), the exact
update is y <- a y + k (1 - a) u with a = exp(-h/T): accurate for any step size.
"""

from __future__ import annotations

import math


def lag_problems(k: float, T: float, y_start: float) -> list[str]:
    found = [f"{name} must be finite, got {v!r}" for name, v in (("k", k), ("T", T), ("y_start", y_start))
             if not math.isfinite(v)]
    if math.isfinite(T) and T <= 0:
        found.append(f"T must be > 0 s, got {T!r}")
    return found


def lag_advance(y: float, u: float, k: float, T: float, h: float) -> float:
    """Exact response after h seconds of constant input u, from output y."""
    a = math.exp(-h / T)
    return a * y + k * (1.0 - a) * u
