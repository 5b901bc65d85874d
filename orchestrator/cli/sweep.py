"""`orchestrator sweep SWEEP --out DIR [--workers N | --dask ADDRESS|local:N]`: DIR/summary.csv."""

from __future__ import annotations

import sys
import time
from pathlib import Path

from ..sweep import CACHE_FOLDER  # the package only: its modules load when a sweep runs
from .command import Command, add_where_arguments, check_where, free_for_file, output_dir


def add_arguments(parser) -> None:
    parser.add_argument("sweep", type=Path, help="sweep file (TOML)")
    parser.add_argument("--out", type=Path, required=True,
                        help=f"output folder: summary.csv, and {CACHE_FOLDER}/ to resume an interrupted sweep")
    add_where_arguments(parser)
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")


def main(args) -> int:
    from ..loading import load_sweep
    from ..sweep import run_sweep

    check_where(args)
    sweep = load_sweep(args.sweep)
    out = output_dir(args.out)
    free_for_file(out / "summary.csv")
    started = time.perf_counter()
    try:
        summary = run_sweep(sweep, out, workers=args.workers, dask=args.dask, progress=not args.no_progress)
    except KeyboardInterrupt:
        print(f"interrupted: finished variants are kept in {out / CACHE_FOLDER}; "
              "run the same command again to resume", file=sys.stderr)
        raise
    seconds = time.perf_counter() - started
    reused = f", {summary.reused} reused from an earlier run" if summary.reused else ""
    print(f"wrote {summary.path}: {len(summary.rows)} variants ({summary.computed} computed{reused}) "
          f"in {seconds:.1f} s")
    if summary.cache_problem:
        print(f"warning: finished variants could not be cached for resuming: {summary.cache_problem}",
              file=sys.stderr)
    for row in summary.failed:
        values = ", ".join(f"{name} = {row[name]:g}" for name in sweep.parameter_columns)
        print(f"failed: {values}: {row['message']}", file=sys.stderr)
    if summary.failed:
        print(f"{len(summary.failed)} of {len(summary.rows)} variants failed", file=sys.stderr)
        return 1
    return 0


COMMAND = Command("sweep", "run a parameter sweep: DIR/summary.csv, one row per variant", add_arguments, main)
