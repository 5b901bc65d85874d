"""Model Exchange FMUs integrated by the orchestrator against `fmpy simulate` on the same FMU.

Two measures, both in this one run, interleaved, best of 3:
  1. The whole command, process start to exit: `orchestrator run X.fmu --out DIR` against
     `fmpy simulate X.fmu --output-file F` with the settings the orchestrator's run took (start,
     stop, step as fmpy's output interval, tolerance: from its result.json). fmpy's command line
     chooses Co-Simulation where an FMU has it, so each FMU is run as a copy holding only its
     <ModelExchange> interface (both tools then integrate it with CVode).
  2. The loop alone, in-process: `orchestrator.master.run` of the loaded scenario against
     `fmpy.simulate_fmu(fmi_type="ModelExchange")` with the same settings.
FMUs: the ME C fixtures (tests/fixtures/c_fmus: LinearSystemME, TimerME) and, where ../shared is
beside the checkout, the Reference FMUs 2.0 BouncingBall, Dahlquist and VanDerPol.

Targets: orchestrator / fmpy <= 1.5 for the median whole command and <= 1.5 for the median loop.
Exits 1 on a miss.

Run: .venv/bin/python benchmarks/model_exchange.py [--target-command 1.5] [--target-loop 1.5] [--repeats 3]
"""

from __future__ import annotations

import argparse
import json
import statistics
import subprocess
import sys
import tempfile
import time
import zipfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from tests.fixtures.c_fmus.build import build_c_fmu  # noqa: E402
from tests.fixtures.paths import SHARED  # noqa: E402

BIN = Path(sys.executable).parent
REFERENCE = ("BouncingBall", "Dahlquist", "VanDerPol")


def model_exchange_only(fmu: Path, folder: Path) -> Path:
    """A copy of the FMU without its <CoSimulation> element (the binary is the same)."""
    copy = folder / fmu.name
    with zipfile.ZipFile(fmu) as source, zipfile.ZipFile(copy, "w", zipfile.ZIP_DEFLATED) as target:
        for info in source.infolist():
            data = source.read(info)
            if info.filename == "modelDescription.xml":
                text = data.decode("utf-8")
                start = text.find("<CoSimulation")
                if start >= 0:
                    end = text.find(">", start)
                    closing = text.find("</CoSimulation>", start)
                    end = closing + len("</CoSimulation>") if text[end - 1] != "/" and closing > 0 else end + 1
                    text = text[:start] + text[end:]
                data = text.encode("utf-8")
            target.writestr(info, data)
    return copy


def subjects(folder: Path) -> list[Path]:
    fixtures = [build_c_fmu(name, ROOT / "build" / "c_fmus") for name in ("LinearSystemME", "TimerME")]
    shared = [SHARED / "reference-fmus-2" / f"{name}.fmu" for name in REFERENCE]
    return fixtures + [model_exchange_only(path, folder) for path in shared if path.is_file()]


def timed(command: list[str]) -> float:
    started = time.perf_counter()
    subprocess.run(command, check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, timeout=600)
    return time.perf_counter() - started


def whole_commands(fmu: Path, out: Path) -> tuple[list[str], list[str], dict]:
    ours = [str(BIN / "orchestrator"), "run", str(fmu), "--out", str(out)]
    subprocess.run(ours, check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, timeout=600)
    settings = json.loads((out / "result.json").read_text(encoding="utf-8"))["settings"]
    experiment = settings["experiment"]
    given = next(iter(settings.get("fmu_tolerance", {}).values()), None)  # the lone component's
    tolerance = given.get("value") if isinstance(given, dict) else given
    theirs = [str(BIN / "fmpy"), "simulate", str(fmu), "--start-time", repr(experiment["start"]),
              "--stop-time", repr(experiment["stop"]), "--output-interval", repr(experiment["step"]),
              "--output-file", str(out / "fmpy.csv")]
    if tolerance is not None:
        theirs += ["--relative-tolerance", repr(tolerance)]
    return ours, theirs, experiment | {"tolerance": tolerance}


def loop_times(fmu: Path, experiment: dict, repeats: int) -> tuple[float, float]:
    from fmpy import simulate_fmu

    from orchestrator.loading import load_scenario
    from orchestrator.master import run

    scenario = load_scenario(fmu)
    ours, theirs = [], []
    for _ in range(repeats):
        started = time.perf_counter()
        run(scenario, estimate=False)
        ours.append(time.perf_counter() - started)
        started = time.perf_counter()
        simulate_fmu(str(fmu), fmi_type="ModelExchange", start_time=experiment["start"], stop_time=experiment["stop"],
                     output_interval=experiment["step"], relative_tolerance=experiment["tolerance"])
        theirs.append(time.perf_counter() - started)
    return min(ours), min(theirs)


def measure(fmu: Path, folder: Path, repeats: int) -> tuple[float, float]:
    out = folder / f"out-{fmu.stem}"
    ours, theirs, experiment = whole_commands(fmu, out)
    pairs = [(timed(ours), timed(theirs)) for _ in range(repeats)]
    command = min(a for a, _ in pairs) / min(b for _, b in pairs)
    loop_ours, loop_theirs = loop_times(fmu, experiment, repeats)
    print(f"{fmu.stem:14s} whole command: orchestrator {min(a for a, _ in pairs):.3f} s, fmpy "
          f"{min(b for _, b in pairs):.3f} s, ratio {command:.2f};  loop: {loop_ours * 1e3:.1f} ms against "
          f"{loop_theirs * 1e3:.1f} ms, ratio {loop_ours / loop_theirs:.2f}")
    return command, loop_ours / loop_theirs


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--target-command", type=float, default=1.5)
    parser.add_argument("--target-loop", type=float, default=1.5)
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()
    with tempfile.TemporaryDirectory(prefix="me-bench-") as tmp:
        folder = Path(tmp)
        ratios = [measure(fmu, folder, args.repeats) for fmu in subjects(folder)]
    command, loop = (statistics.median(r[k] for r in ratios) for k in (0, 1))
    passed = command <= args.target_command and loop <= args.target_loop
    print(f"median over {len(ratios)} FMUs: whole command {command:.2f} (target <= {args.target_command}), "
          f"loop {loop:.2f} (target <= {args.target_loop})  {'PASS' if passed else 'FAIL'}")
    return 0 if passed else 1


if __name__ == "__main__":
    sys.exit(main())
