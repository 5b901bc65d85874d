"""Validation time against the size of the scenario file: 10 000, 20 000 and 40 000 unknown
parameters (each one a problem with a suggestion). Linear time shows as a ratio near 2 per
doubling (the review found 108 s for 20 000 keys: quadratic).

Run: .venv/bin/python benchmarks/validation_scaling.py
"""

from __future__ import annotations

import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from antiresonance.fmu_library import library  # noqa: E402


def scenario(path: Path, fmu: Path, keys: int) -> Path:
    lines = ["[components.a]", f'fmu = "{fmu}"', "[components.a.parameters]",
             *(f"p{i} = {i}" for i in range(keys)), "[experiment]", "stop = 1.0", "step = 0.1"]
    path.write_text("\n".join(lines) + "\n")
    return path


def seconds(path: Path, repeats: int = 3) -> float:
    """Best of `repeats` wall times of `orchestrator validate path`."""
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        done = subprocess.run([sys.executable, "-m", "orchestrator.cli", "validate", str(path)], capture_output=True,
                              text=True)
        assert done.returncode == 2
        times.append(time.perf_counter() - start)
    return min(times)


def main() -> None:
    fmu = library().fmu("Sine")
    with tempfile.TemporaryDirectory() as folder:
        base = seconds(scenario(Path(folder) / "empty.toml", fmu, 1))
        print(f"{'keys':>8} {'seconds':>8} {'minus start-up':>15} {'ratio':>6}")
        previous = None
        for keys in (10_000, 20_000, 40_000):
            net = seconds(scenario(Path(folder) / f"k{keys}.toml", fmu, keys)) - base
            ratio = f"{net / previous:6.2f}" if previous else ""
            print(f"{keys:>8} {net + base:8.2f} {net:15.2f} {ratio:>6}")
            previous = net


if __name__ == "__main__":
    main()
