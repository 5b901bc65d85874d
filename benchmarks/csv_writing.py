"""result.csv writing speed: the bulk writer against the old way, measured in the same run.

For a 200 s run's table at 1 ms (200 001 rows x 6 columns: time and five signals of mixed
magnitudes), written to a temporary folder, best of REPEATS with the writers alternating (so that
a busy machine slows all alike), as wall time and as this process's CPU time:
  row-by-row   the csv module, one writerow per row (Python's repr of every float)
  np.savetxt   fmt="%.17g", what Result.to_csv did before (one Python % per row)
  bulk         orchestrator.results.csv_writer.write_csv (Result.to_csv now)
and checks that the bulk file reads back bit for bit; for scale, result.mat (`--format mat`, float64
binary) of the same table. Run: .venv/bin/python benchmarks/csv_writing.py
"""

from __future__ import annotations

import csv
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from orchestrator.results import Result, read_csv  # noqa: E402
from orchestrator.results.csv_writer import write_csv  # noqa: E402
from orchestrator.results.mat_writer import write_mat  # noqa: E402

ROWS, SIGNALS, REPEATS = 200_001, 5, 3


def table() -> Result:
    rng = np.random.default_rng(0)
    data = np.empty((ROWS, 1 + SIGNALS))
    data[:, 0] = np.arange(ROWS) * 1e-3
    data[:, 1:] = rng.standard_normal((ROWS, SIGNALS)) * 10.0 ** rng.integers(-6, 6, (ROWS, SIGNALS))
    return Result(["time", *(f"block{i}.y" for i in range(SIGNALS))], data)


def row_by_row(result: Result, path: Path) -> None:
    with path.open("w", newline="") as out:
        writer = csv.writer(out, lineterminator="\n")
        writer.writerow(result.columns)
        for row in result.data.tolist():
            writer.writerow(row)


def savetxt(result: Result, path: Path) -> None:
    with path.open("wb") as out:
        out.write((",".join(result.columns) + "\n").encode())
        np.savetxt(out, result.data, delimiter=",", fmt="%.17g")


def _timed(call) -> float:
    started = time.perf_counter()
    call()
    return time.perf_counter() - started


def main() -> None:
    result = table()
    with tempfile.TemporaryDirectory() as folder:
        paths = {name: Path(folder) / f"{name}.csv" for name in ("row-by-row", "np.savetxt", "bulk")}
        writers = {"row-by-row": lambda p: row_by_row(result, p), "np.savetxt": lambda p: savetxt(result, p),
                   "bulk": lambda p: write_csv(p, result.columns, result.data)}
        best = dict.fromkeys(writers, float("inf"))
        cpu = dict.fromkeys(writers, float("inf"))
        for _ in range(REPEATS):
            for name, write in writers.items():
                started, cpu_started = time.perf_counter(), time.process_time()
                write(paths[name])
                best[name] = min(best[name], time.perf_counter() - started)
                cpu[name] = min(cpu[name], time.process_time() - cpu_started)
        print(f"{ROWS} rows x {1 + SIGNALS} columns, best of {REPEATS} (wall time, and this process's CPU time, "
              "which a shared machine inflates less):")
        for name, seconds in best.items():
            size = paths[name].stat().st_size / 1e6
            print(f"  {name:<11} {seconds * 1e3:8.1f} ms wall {cpu[name] * 1e3:8.1f} ms CPU  {size:5.1f} MB  "
                  f"{size / seconds:6.1f} MB/s")
        for old in ("row-by-row", "np.savetxt"):
            print(f"ratio {old} / bulk: {best[old] / best['bulk']:.1f}x wall, {cpu[old] / cpu['bulk']:.1f}x CPU")
        mat = Path(folder) / "result.mat"
        seconds = min(_timed(lambda: write_mat(mat, result.columns, result.data)) for _ in range(REPEATS))
        print(f"  result.mat  {seconds * 1e3:8.1f} ms  {mat.stat().st_size / 1e6:5.1f} MB")
        back = read_csv(paths["bulk"]).data
        print("bulk file reads back bit for bit:", np.array_equal(back.view(np.uint64), result.data.view(np.uint64)))


if __name__ == "__main__":
    main()
