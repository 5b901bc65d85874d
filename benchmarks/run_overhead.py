"""The fixed cost of `orchestrator run`, before and after the architecture change, in one run.

"Before" is the tree at BASELINE (the flat package, whose `ensure_fresh` re-hashed blocks/ and
scanned every installed distribution on each command), unpacked from git into a temporary folder
and run with this venv's Python. "After" is this checkout. Both run the fig2 scenario cut to one
communication step with `--no-plot`, so the wall time is process start to first step plus the
one step and a two-row CSV. Also printed: the time to decide that the scenario's FMUs are fresh.

Run: .venv/bin/python benchmarks/run_overhead.py [--repeats N] [--baseline COMMIT]
"""

from __future__ import annotations

import argparse
import os
import re
import subprocess
import sys
import tarfile
import tempfile
import time
from io import BytesIO
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
BASELINE = "1eb9178"  # the last commit before the package tree (issue 9)
FIG2 = "scenarios/fig2_sine_2hz.toml"

# The freshness decision alone, in each tree (printed in seconds by the child).
FRESH_BEFORE = """import time; t = time.perf_counter()
from orchestrator.build import ensure_fresh; from orchestrator.scenario import fmu_paths
ensure_fresh(fmu_paths({scenario!r})); print(time.perf_counter() - t)"""
FLOOR = "import numpy, fmpy.fmi2"  # interpreter start and the imports no FMI run in Python avoids
# Process start to the first step of the time loop, the measure: the CLI as the
# `orchestrator` script runs it, with the loop wrapped to print the (system-wide, monotonic)
# perf_counter when it starts; the parent took its own just before starting the process.
FIRST_STEP = """import sys, time
import orchestrator.master
runner = sys.modules["orchestrator.master.run"]  # the module (the package exports its function)
time_loop = runner.time_loop
def timed(*args, **kwargs):
    print("first step at", time.perf_counter(), file=sys.stderr, flush=True)
    return time_loop(*args, **kwargs)
runner.time_loop = timed
sys.argv = ["orchestrator", *{argv!r}]
from orchestrator.cli import entry
entry()"""
FRESH_AFTER = """import time; t = time.perf_counter()
from antiresonance.fmu_library import library; lib = library(); lib.fmu("Sine"); lib.fmu("Swimmer")
print(time.perf_counter() - t)"""


def unpack(commit: str, dest: Path) -> Path:
    archive = subprocess.run(["git", "-C", str(ROOT), "archive", "--format=tar", commit],
                             check=True, capture_output=True).stdout
    with tarfile.open(fileobj=BytesIO(archive)) as tar:
        tar.extractall(dest, filter="data")
    return dest


def one_step_scenario(tree: Path) -> Path:
    text = (tree / FIG2).read_text()
    text = re.sub(r"(?m)^stop = .*$", "stop = 0.001", text)
    path = tree / "scenarios" / "one_step.toml"
    path.write_text(text)
    return path


def command_env(tree: Path) -> dict[str, str]:
    """As a user's shell runs it: bytecode caching on (some sandboxes export PYTHONDONTWRITEBYTECODE,
    which makes every run compile the tree's ~100 modules from source: ~0.2 s of the fixed cost)."""
    env = {key: value for key, value in os.environ.items() if key != "PYTHONDONTWRITEBYTECODE"}
    return {**env, "PYTHONPATH": str(tree)}


def best_wall(command: list[str], cwd: Path, env: dict[str, str], repeats: int) -> float:
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        subprocess.run(command, cwd=cwd, env=env, check=True, capture_output=True)
        times.append(time.perf_counter() - start)
    return min(times)


def best_first_step(argv: list[str], cwd: Path, env: dict[str, str], repeats: int) -> float:
    """Process start to the loop's first step, best of `repeats` (the time loop wrapped, FIRST_STEP)."""
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        done = subprocess.run([sys.executable, "-c", FIRST_STEP.format(argv=argv)], cwd=cwd, env=env, check=True,
                              capture_output=True, text=True)
        times.append(float(re.search(r"first step at (\S+)", done.stderr)[1]) - start)
    return min(times)


def measure(tree: Path, fresh_code: str, repeats: int, out: Path) -> tuple[float, float]:
    scenario = one_step_scenario(tree)
    env = command_env(tree)
    run = [sys.executable, "-m", "orchestrator.cli", "run", str(scenario), "--out", str(out), "--no-plot"]
    subprocess.run(run, cwd=tree, env=env, check=True, capture_output=True)  # builds the FMUs if needed
    wall = best_wall(run, tree, env, repeats)
    fresh = min(float(subprocess.run([sys.executable, "-c", fresh_code.format(scenario=str(scenario))], cwd=tree,
                                     env=env, check=True, capture_output=True, text=True).stdout)
                for _ in range(repeats))
    return wall, fresh


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=5, help="best of N")
    parser.add_argument("--baseline", default=BASELINE)
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as folder:
        base = Path(folder)
        before = measure(unpack(args.baseline, base / "before"), FRESH_BEFORE, args.repeats, base / "out-before")
        tree = unpack("HEAD", base / "after")
        after = measure(tree, FRESH_AFTER, args.repeats, base / "out-after")
        argv = ["run", str(one_step_scenario(tree)), "--out", str(base / "out-first"), "--no-plot"]
        first_step = best_first_step(argv, tree, command_env(tree), args.repeats)
    print(f"orchestrator run, one step, --no-plot (best of {args.repeats}; {os.cpu_count()} cores, "
          f"load {os.getloadavg()[0]:.2f})")
    print(f"  {'':28}{'before':>10}{'after':>10}{'ratio':>8}")
    print(f"  {'process start to exit':28}{before[0]:9.3f}s{after[0]:9.3f}s{after[0] / before[0]:8.2f}")
    print(f"  {'deciding the FMUs are fresh':28}{before[1]:9.3f}s{after[1]:9.3f}s{after[1] / before[1]:8.2f}")
    print(f"  {'process start to first step':28}{'':>10}{first_step:9.3f}s   (the issue's target: < 0.3 s)")
    floor = best_wall([sys.executable, "-c", FLOOR], ROOT, command_env(ROOT), args.repeats)
    print(f"  floor: `python -c '{FLOOR}'` {floor:.3f}s (what any fmpy-based tool pays before its first "
          f"step here); run above it: before {before[0] - floor:.3f}s, after {after[0] - floor:.3f}s")


if __name__ == "__main__":
    main()
