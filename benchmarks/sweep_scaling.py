"""Sweep scaling: one 20-variant sweep (Fig. 2 scenario, 5 s runs) on 1 worker, on 2 local
worker processes and on a Dask LocalCluster of 2 workers, in one run; prints wall times and the
parallel efficiency T1 / (N * TN). Every run starts from an empty cache (nothing is reused).

    .venv/bin/python benchmarks/sweep_scaling.py [--variants 20] [--stop 5]
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time
from pathlib import Path

from orchestrator.loading import load_sweep
from orchestrator.sweep import run_sweep

ROOT = Path(__file__).resolve().parent.parent
SCENARIO = ROOT / "scenarios" / "fig2_sine_2hz.toml"
SWEEP = """\
scenario = "{scenario}"
[experiment]
stop = {stop}
[vary]
"source.f" = {{ linspace = [1.0, 5.0, {variants}] }}
[metrics]
speed = {{ kind = "mean_abs", signal = "plant.vx", window = 2.0, frequency = "source.f" }}
amp_phi1 = {{ kind = "amplitude_deg", signal = "plant.phi1", window = 2.0, frequency = "source.f" }}
"""


def timed_sweep(sweep, **where) -> tuple[float, list]:
    with tempfile.TemporaryDirectory() as out:
        started = time.perf_counter()
        summary = run_sweep(sweep, out, progress=False, **where)
        seconds = time.perf_counter() - started
    assert summary.computed == len(sweep.variants) and not summary.failed
    return seconds, summary.rows


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--variants", type=int, default=20)
    parser.add_argument("--stop", type=float, default=5.0, help="seconds simulated per variant")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as folder:
        path = Path(folder) / "scaling.toml"
        path.write_text(SWEEP.format(scenario=SCENARIO, stop=args.stop, variants=args.variants))
        sweep = load_sweep(path)

    print(f"{len(sweep.variants)} variants of {args.stop:g} s ({sweep.scenario.experiment.n_steps} steps each); "
          f"{os.cpu_count()} cores, load average {os.getloadavg()[0]:.2f} (other load lowers the efficiency)")
    serial, rows = timed_sweep(sweep, workers=1)
    print(f"1 worker (in process)   {serial:6.2f} s")
    pooled, pooled_rows = timed_sweep(sweep, workers=2)
    print(f"2 local workers         {pooled:6.2f} s   efficiency {serial / (2 * pooled):5.1%}  (incl. worker start)")

    import distributed

    started = time.perf_counter()
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None,
                                  silence_logs=40) as cluster:
        startup = time.perf_counter() - started
        on_dask, dask_rows = timed_sweep(sweep, dask=cluster.scheduler_address)
    print(f"Dask LocalCluster(2)    {on_dask:6.2f} s   efficiency {serial / (2 * on_dask):5.1%}  "
          f"(cluster start {startup:.2f} s not included)")
    print("identical rows on all three:", rows == pooled_rows == dask_rows)


if __name__ == "__main__":
    main()
