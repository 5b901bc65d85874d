"""Parameter sweeps: a sweep file names a scenario, the values to vary and the metrics to compute.

    sweep = orchestrator.loading.load_sweep("scenarios/fig5_frequency_sweep.toml")  # ScenarioError lists all
    summary = run_sweep(sweep, "out/fig5", workers=None, dask=None)  # -> SweepSummary, out/fig5/summary.csv

Parts: `spec` (Sweep, Variant, Metric), `expressions` (safe [derive] arithmetic), `metric_kinds`
(the metric registry), `cache` (resume), `run` (run_sweep), `variant` (the worker side),
`executors` (serial, local pool, Dask). Imported lazily: `orchestrator sweep --help` stays quick.
"""

from __future__ import annotations

import importlib

CACHE_FOLDER = ".sweep-cache"  # OUT/.sweep-cache/<key>.json: finished variants, for resuming (cache.py)
_EXPORTS = {"Metric": ".spec", "Sweep": ".spec", "Variant": ".spec",
            "SweepSummary": ".run", "run_sweep": ".run"}
__all__ = ["CACHE_FOLDER", *_EXPORTS]


def __getattr__(name: str):
    if name not in _EXPORTS:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    return getattr(importlib.import_module(_EXPORTS[name], __name__), name)
