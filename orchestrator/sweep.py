"""Parameter sweeps: run the variants of a sweep file and summarise them.

    sweep = load_sweep("scenarios/fig5_frequency_sweep.toml")       # validates; ScenarioError lists all
    summary = run_sweep(sweep, "out/fig5", workers=None, dask=None)  # -> SweepSummary, out/fig5/summary.csv

Variants run in this process (workers=1), on a local process pool (the default: all cores) or on
Dask (`dask` is an address or "local:N"). A variant's own failure is recorded in its row and the
sweep goes on. Finished variants are cached under OUT/.sweep-cache, so rerunning an interrupted
sweep computes only the missing ones.
"""

from __future__ import annotations

import csv
import dataclasses
import io
import os
import sys
import tempfile
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from .executors import DaskExecutor, LocalPoolExecutor, SerialExecutor, WorkerLost
from .scenario import Scenario
from .sweep_cache import CACHE_FOLDER, SweepCache, file_digest, variant_key
from .sweep_file import Sweep, Variant, load_sweep, sweep_fmu_paths
from .sweep_variant import VariantJob, failed, run_variant

__all__ = ["CACHE_FOLDER", "Sweep", "SweepSummary", "Variant", "load_sweep", "run_sweep", "sweep_fmu_paths"]
SUMMARY = "summary.csv"


@dataclass
class SweepSummary:
    columns: list[str]
    rows: list[dict[str, Any]]  # one per variant, in grid order
    computed: int  # variants run this time
    reused: int  # variants taken from the cache of an earlier run
    path: Path | None = None  # summary.csv

    @property
    def failed(self) -> list[dict[str, Any]]:
        return [row for row in self.rows if row["status"] != "ok"]

    def to_csv(self, path: str | Path) -> Path:
        """Write atomically: a reader never sees a half-written file."""
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        text = io.StringIO()
        writer = csv.writer(text, lineterminator="\n")
        writer.writerow(self.columns)
        for row in self.rows:
            writer.writerow([_csv_value(row.get(column)) for column in self.columns])
        fd, temporary = tempfile.mkstemp(prefix=f".{path.name}.", dir=path.parent)
        try:
            with os.fdopen(fd, "w", encoding="utf-8", newline="") as out:
                out.write(text.getvalue())
            os.replace(temporary, path)
        except BaseException:
            os.unlink(temporary)
            raise
        return path


def _csv_value(value: Any) -> str:
    if value is None:
        return ""
    if isinstance(value, bool):
        return "true" if value else "false"
    return repr(value) if isinstance(value, float) else str(value)


def run_sweep(sweep: Sweep, out_dir: str | Path, workers: int | None = None, dask: str | None = None,
              progress: bool = True, retries: int = 2) -> SweepSummary:
    """Run every variant not already in OUT/.sweep-cache, write OUT/summary.csv, return the summary.
    A variant's own failure is recorded in its row; the sweep goes on."""
    out_dir = Path(out_dir)
    cache = SweepCache(out_dir / CACHE_FOLDER)
    digests = {name: file_digest(c.fmu) for name, c in sweep.scenario.components.items()}
    records: dict[str, dict[str, Any]] = {}
    jobs: dict[str, VariantJob] = {}
    keys: list[str] = []
    for variant in sweep.variants:
        scenario = dataclasses.replace(sweep.scenario.with_overrides(variant.overrides),
                                       experiment=sweep.scenario.experiment)
        values = {**sweep.constants, **variant.values}
        key = variant_key(scenario, values, list(sweep.metrics))
        keys.append(key)
        if key in records or key in jobs:
            continue
        cached = cache.get(key)
        if cached is not None:
            records[key] = cached
        else:
            shipped = digests if dask else None
            jobs[key] = VariantJob(scenario, sweep.metrics, values, shipped)
    reused = len(records)
    if jobs:
        executor = _executor(workers, dask, sweep.scenario, digests, retries)
        with executor, _progress(sweep.path.stem, len(jobs), progress) as bar:
            for key, outcome in executor.map_unordered(run_variant, jobs):
                record = failed(outcome.message) if isinstance(outcome, WorkerLost) else outcome
                cache.put(key, record)
                records[key] = record
                bar.update(1)
    rows = [_row(sweep, variant, records[key]) for variant, key in zip(sweep.variants, keys, strict=True)]
    summary = SweepSummary(sweep.columns, rows, computed=len(jobs), reused=reused)
    summary.path = summary.to_csv(out_dir / SUMMARY)
    return summary


def _row(sweep: Sweep, variant: Variant, record: dict[str, Any]) -> dict[str, Any]:
    row: dict[str, Any] = dict(variant.values)
    for metric in sweep.metrics:
        row[metric.name] = record["metrics"].get(metric.name)
    row["status"], row["message"] = record["status"], record["message"]
    return row


def _executor(workers: int | None, dask: str | None, scenario: Scenario, digests: dict[str, str], retries: int):
    if dask:
        files = {digests[name]: c.fmu for name, c in scenario.components.items()}
        return DaskExecutor(dask, files, retries=retries)
    if workers == 1:
        return SerialExecutor()
    return LocalPoolExecutor(workers, retries=retries)


def _progress(label: str, total: int, enabled: bool):
    from tqdm import tqdm

    return tqdm(total=total, desc=label, disable=not enabled, unit="variant", file=sys.stderr, dynamic_ncols=True)
