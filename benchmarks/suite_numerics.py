"""`orchestrator reproduce` as a user runs it (the whole command, full grids), three ways in one run:
the suite with the numerics it had before issue 12 (every co-simulation at 1 ms with held inputs:
the baseline), with the numerics it ships (scenarios/: longer steps with input extrapolation), and
under step-size control (`--tolerance`). Each way runs `--repeat` times, the ways interleaved
(a machine whose speed drifts shifts them alike); printed: each way's best wall time and CPU
time (the command and its workers), the claims that pass, and the ratios to the baseline's best.

The baseline suite is a copy of scenarios/ with `step = 1e-3` and no `extrapolation` in every
scenario and sweep file, run by the same code.

    .venv/bin/python benchmarks/suite_numerics.py [--tolerance 1e-3] [--quick] [--repeat 2]
"""

from __future__ import annotations

import argparse
import re
import resource
import shutil
import subprocess
import sys
import tempfile
import time
import tomllib
from pathlib import Path

import tomli_w

ROOT = Path(__file__).resolve().parents[1]
ORCHESTRATOR = Path(sys.executable).with_name("orchestrator")


def held_at_1ms(folder: Path) -> None:
    """Every scenario and sweep file of `folder` at step 1 ms with held inputs."""
    for path in folder.glob("*.toml"):
        document = tomllib.loads(path.read_text())
        experiment = document.get("experiment")
        if experiment is None or ("step" not in experiment and "extrapolation" not in experiment):
            continue
        experiment.pop("extrapolation", None)
        if "scenario" not in document or "step" in experiment:  # a sweep file inherits its scenario's step
            experiment["step"] = 1e-3
        path.write_text(tomli_w.dumps(document))


def reproduce(suite: Path, out: Path, *options: str) -> tuple[float, float, str]:
    """(wall seconds, CPU seconds of the command and its workers, the 'N of M claims pass' words)."""
    started, cpu = time.perf_counter(), _children_cpu()
    done = subprocess.run([str(ORCHESTRATOR), "reproduce", "--suite", str(suite), "--out", str(out),
                           "--no-progress", *options], capture_output=True, text=True)
    wall, cpu = time.perf_counter() - started, _children_cpu() - cpu
    found = re.search(r"\d+ of \d+ claims pass", done.stdout)
    return wall, cpu, found.group(0) if found else f"exit {done.returncode}: {done.stderr.strip()[-200:]}"


def _children_cpu() -> float:
    """User + system CPU of every finished descendant (the pool workers are the command's children)."""
    usage = resource.getrusage(resource.RUSAGE_CHILDREN)
    return usage.ru_utime + usage.ru_stime


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--tolerance", default="1e-3")
    parser.add_argument("--quick", action="store_true")
    parser.add_argument("--repeat", type=int, default=2)
    args = parser.parse_args()
    quick = ["--quick"] if args.quick else []
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        baseline = tmp / "baseline"
        shutil.copytree(ROOT / "scenarios", baseline, ignore=shutil.ignore_patterns("__pycache__", "*.py"))
        held_at_1ms(baseline)
        runs = [("before: every co-simulation at 1 ms, held inputs", baseline / "paper_suite.toml", []),
                ("shipped: the scenarios' steps and extrapolation", ROOT / "scenarios" / "paper_suite.toml", []),
                (f"under step-size control, --tolerance {args.tolerance}", ROOT / "scenarios" / "paper_suite.toml",
                 ["--tolerance", args.tolerance])]
        best: dict[str, tuple[float, float, str]] = {}
        for attempt in range(args.repeat):
            for k, (label, suite, options) in enumerate(runs):
                wall, cpu, claims = reproduce(suite, tmp / f"out{attempt}_{k}", *quick, *options)
                print(f"  ({label}: {wall:.1f} s wall, {cpu:.1f} s CPU)", flush=True)
                best[label] = min(best.get(label, (wall, cpu, claims)), (wall, cpu, claims))
        wall0, cpu0, _ = best[runs[0][0]]
        print(f"{'':<55} {'wall':>8} {'CPU':>8}  {'claims':<22} {'wall, CPU / baseline'}")
        for label, (wall, cpu, claims) in best.items():
            print(f"{label:<55} {wall:7.1f}s {cpu:7.1f}s  {claims:<22} {wall / wall0:5.2f}x {cpu / cpu0:5.2f}x")


if __name__ == "__main__":
    main()
