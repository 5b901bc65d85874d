"""Full-grid frequency responses (0.5-10 Hz, 25 points) of the swimmer FMUs against the plain model.

For Swimmer (dry and wet), Swimmer4 and Swimmer5 (wet): `orchestrator frequency-response` on the
FMU, then the largest gain / phase deviation from the plain model's P(jw) over the settled points,
and each located peak and dip against the model's (undamped eigenproblems when dry, a fine-grid
minimum of |P| when wet). Takes several minutes on 2 cores.

Run: .venv/bin/python benchmarks/frequency_response.py [OUT]
"""

from __future__ import annotations

import csv
import math
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from antiresonance.blocks.chain_dynamics import TOTAL_MASS, ChainParameters, LinkChain  # noqa: E402
from antiresonance.fmu_library import library  # noqa: E402
from orchestrator.cli import main  # noqa: E402

HZ = 2 * np.pi
CASES = (("Swimmer", 3, False), ("Swimmer", 3, True), ("Swimmer4", 4, True), ("Swimmer5", 5, True))


def model_extremes(chain: LinkChain, kind: str) -> list[float]:
    f = np.linspace(0.5, 10, 38001)
    g = np.abs(chain.transfer(HZ * f, 0.0))
    s = 1 if kind == "peak" else -1
    return [float(f[i]) for i in range(1, len(f) - 1) if s * g[i] > s * g[i - 1] and s * g[i] > s * g[i + 1]]


def one_case(out: Path, fmu: Path, n: int, water: bool) -> None:
    scenario = out / f"{fmu.stem}_{'wet' if water else 'dry'}.toml"
    scenario.write_text(f'[components.plant]\nfmu = "{fmu.as_posix()}"\nparameters = {{ water = '
                        f'{"true" if water else "false"} }}\n[experiment]\nstart = 0.0\nstop = 1.0\nstep = 1e-3\n')
    folder = out / scenario.stem
    started = time.perf_counter()
    main(["frequency-response", str(scenario), "--input", "plant.u", "--output", "plant.phi1", "--out", str(folder),
          "--band", "0.5:10", "--points", "25", "--amplitude", "1e-6", "--rtol", "1e-4"])
    seconds = time.perf_counter() - started
    chain = LinkChain(ChainParameters(masses=(TOTAL_MASS / n,) * n, water=water))
    with (folder / "frequency_response.csv").open() as source:
        rows = [r for r in csv.DictReader(source) if r["plant.phi1.settled"] == "true"]
    gain = max(abs(float(r["plant.phi1.gain"]) / abs(chain.transfer(HZ * float(r["frequency_hz"]), 0.0)[0]) - 1)
               for r in rows)
    phase = max(abs((float(r["plant.phi1.phase_deg"]) - math.degrees(np.angle(
        chain.transfer(HZ * float(r["frequency_hz"]), 0.0)[0])) + 180) % 360 - 180) for r in rows)
    print(f"{scenario.stem}: {len(rows)} settled points in {seconds:.0f} s; max gain error {100 * gain:.3f} %, "
          f"max phase error {phase:.3f} deg")
    with (folder / "features.csv").open() as source:
        for x in csv.DictReader(source):
            exact = model_extremes(chain, x["kind"])
            f = float(x["frequency_hz"])
            nearest = min(exact, key=lambda e: abs(e - f)) if exact else math.nan
            print(f"  {x['kind']} {f:.5g} Hz +- {float(x['uncertainty_hz']):.2g} (model {nearest:.5g} Hz, "
                  f"{100 * (f / nearest - 1):+.3f} %)")


def run(out: Path) -> None:
    fmus = {outcome.name: outcome.path for outcome in library().build_all()}
    for name, n, water in CASES:
        one_case(out, fmus[name], n, water)


if __name__ == "__main__":
    if len(sys.argv) > 1:
        run(Path(sys.argv[1]))
    else:
        with tempfile.TemporaryDirectory() as folder:
            run(Path(folder))
