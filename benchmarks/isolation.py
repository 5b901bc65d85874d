"""What an isolated FMU (`isolation = "process"`, fmi.isolated) costs against the same FMU in the
master's process, all measured in this one run:

  1. per call, on one LinearSystem instance (a light C FMU): the round trip of an empty batch
     (the wake-up alone), a step, and the master's write + step + read of a step (one round trip:
     the write is queued, the read comes back with the step);
  2. per FMU-step of `orchestrator.master.run` on a chain of two LinearSystems fed back into each
     other (Gauss-Seidel, 1 ms), and on the fig2 scenario (Sine -> Swimmer, pythonfmu blocks): the
     slope between a short and a long run, so that the workers' start cancels; also that start
     (a run of one step).

Target (docs/isolation.md argues it): isolation adds at most TARGET_ADDED_US microseconds per
FMU-step, on both scenarios. The cost is the wake-up of a process and back, whatever the FMU does,
so the ratio is large for FMUs whose step costs microseconds (printed, not a target: an in-process
LinearSystem step is ~1 us of ctypes, a fig2 block's ~10 us) and small for those that compute.
Best of REPEATS, the isolated and in-process runs interleaved. Exits 1 when the target is missed.

Run: .venv/bin/python benchmarks/isolation.py [--target-added-us 100]
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from orchestrator.fmi import new_instance, read_model_info  # noqa: E402
from orchestrator.fmi.buffers import TypedBuffer  # noqa: E402
from orchestrator.loading import load_scenario  # noqa: E402
from orchestrator.master import run  # noqa: E402
from orchestrator.model.scenario import Scenario  # noqa: E402
from orchestrator.validate.interface import with_isolation  # noqa: E402
from tests.fixtures.c_fmus.build import build_c_fmu  # noqa: E402
from tests.fixtures.c_fmus.scenarios import scenario as c_scenario  # noqa: E402

FIG2 = ROOT / "scenarios" / "fig2_sine_2hz.toml"
REPEATS = 5
TARGET_ADDED_US = 100.0
CALLS = 20_000


def best_of(functions: dict[str, object]) -> dict[str, float]:
    """Seconds of each function, best of REPEATS, interleaved (a loaded machine affects all alike)."""
    times: dict[str, list[float]] = {name: [] for name in functions}
    for _ in range(REPEATS):
        for name, function in functions.items():
            start = time.perf_counter()
            function()  # type: ignore[operator]
            times[name].append(time.perf_counter() - start)
    return {name: min(found) for name, found in times.items()}


def per_call(fmu: Path) -> None:
    """Microseconds per call on one opened instance, in-process and isolated."""
    loops = {}
    opened = []
    for isolation in ("none", "process"):
        instance = new_instance("a", dataclasses.replace(read_model_info(fmu), isolation=isolation))
        instance.open(0.0, 1e9)
        opened.append(instance)
        instance.enter_initialization_mode()
        instance.exit_initialization_mode()
        out, inp = TypedBuffer("Real", 1), TypedBuffer("Real", 1)
        read, write, step = instance.reader("Real", ["y"], out.values), instance.writer("Real", ["u"], inp.values), \
            instance.stepper()

        def steps(step=step):
            for k in range(CALLS):
                step(k * 1e-3, 1e-3, 1)

        def exchanges(step=step, read=read, write=write):
            for k in range(CALLS):
                write()
                step(k * 1e-3, 1e-3, 1)
                read()
        loops[f"step {isolation}"], loops[f"write+step+read {isolation}"] = steps, exchanges
        link = getattr(instance, "_link", None)
        if link is not None:
            def wake(link=link):
                link.views.control[0] = 0  # an empty batch
                for _ in range(CALLS):
                    link.fast()
            loops["empty batch process"] = wake
    try:
        found = {name: seconds / CALLS * 1e6 for name, seconds in best_of(loops).items()}
    finally:
        for instance in opened:
            instance.close()
    print(f"per call, LinearSystem (us): wake-up alone (empty batch) {found['empty batch process']:.1f}")
    for what in ("step", "write+step+read"):
        print(f"  {what:16s} in-process {found[f'{what} none']:6.2f}   isolated {found[f'{what} process']:6.2f}   "
              f"added {found[f'{what} process'] - found[f'{what} none']:6.2f}")


def with_steps(scenario: Scenario, n: int) -> Scenario:
    exp = scenario.experiment
    return scenario.with_experiment(stop=exp.start + n * exp.step)


def per_step(label: str, scenario: Scenario, short: int, long: int) -> tuple[float, float]:
    """Microseconds per FMU-step, in-process and isolated (slope between `short` and `long` steps)."""
    isolated = with_isolation(scenario)
    runs = {f"{kind} {n}": (lambda s=s, n=n: run(with_steps(s, n), estimate=False))
            for kind, s in (("none", scenario), ("process", isolated)) for n in (1, short, long)}
    found = best_of(runs)
    width = len(scenario.components)
    slope = {kind: (found[f"{kind} {long}"] - found[f"{kind} {short}"]) / (long - short) / width * 1e6
             for kind in ("none", "process")}
    start = found["process 1"] - found["none 1"]
    print(f"{label:34s} us/FMU-step: in-process {slope['none']:7.2f}   isolated {slope['process']:7.2f}   "
          f"ratio {slope['process'] / slope['none']:5.2f}   added {slope['process'] - slope['none']:6.2f}   "
          f"(start of {width} workers: {start:.2f} s)")
    return slope["none"], slope["process"]


def verdict(target: str, measured: str, ok: bool) -> bool:
    print(f"  target: {target}  measured: {measured}  {'PASS' if ok else 'MISS'}")
    return ok


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--target-added-us", type=float, default=TARGET_ADDED_US,
                        help=f"largest added us per FMU-step (default {TARGET_ADDED_US:g})")
    args = parser.parse_args()
    fmu = build_c_fmu("LinearSystem", ROOT / "build" / "c_fmus")
    per_call(fmu)
    chain = c_scenario(ROOT / "benchmarks", {"a": (fmu, {"a": -2.0, "x_start": 1.0}), "b": (fmu, {})},
                       ["a.y -> b.u", "b.y -> a.u"], stop=1.0, step=1e-3)
    ok = True
    for label, scenario, short, long in (("LinearSystem chain (C, 2 FMUs)", chain, 2_000, 20_000),
                                         ("fig2 Sine -> Swimmer (pythonfmu)", load_scenario(FIG2), 500, 5_000)):
        in_process, isolated = per_step(label, scenario, short, long)
        ok &= verdict(f"added <= {args.target_added_us:g} us/FMU-step", f"{isolated - in_process:.1f}",
                      isolated - in_process <= args.target_added_us)
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
