"""`orchestrator run SCENARIO|X.fmu --out DIR [--set k=v ...] [--stop S] [--no-plot]`: DIR/result.csv (+ .png)."""

from __future__ import annotations

import time
from pathlib import Path

from ..errors import Interrupted, UserError
from ..signals import stop_signals_as_flag
from .command import Command, free_for_file, output_dir
from .progress import RunProgress
from .validate import add_scenario_arguments, load


def add_arguments(parser) -> None:
    add_scenario_arguments(parser)
    parser.add_argument("--out", type=Path, required=True, help="output folder: result.csv, result.png")
    parser.add_argument("--no-plot", action="store_true", help="do not write result.png")


def main(args) -> int:
    from ..master import run

    scenario = load(args)
    out = output_dir(args.out)
    for name in ("result.csv", "result.png"):
        free_for_file(out / name)
    # From here on a stop signal only raises a flag (the run checks its own between FMU calls), so
    # the rows computed are always written and no stale file looks like this run's.
    with stop_signals_as_flag() as interrupted:
        started = time.perf_counter()
        progress = RunProgress(str(args.scenario))
        try:
            result = run(scenario, progress)
        finally:
            progress.close()
        seconds = time.perf_counter() - started
        try:
            csv = result.to_csv(out / "result.csv")
        except OSError as exc:
            raise UserError(f"{out / 'result.csv'}: cannot write: {exc.strerror or exc}") from None
        if interrupted or args.no_plot or len(result) < 2:
            (out / "result.png").unlink(missing_ok=True)
        else:
            from ..results.plot import plot_result  # matplotlib only when a plot is wanted

            plot_result(result, out / "result.png", title=scenario.description or scenario.path.name)
    if result.stopped is not None:
        print(f"wrote {csv} ({len(result)} rows computed before the stop)")
        raise result.stopped
    if interrupted:
        raise Interrupted(f"interrupted while writing the results; {csv} holds all {len(result)} rows")
    if result.ended_by is not None:
        print(result.ended_by)
        print(f"wrote {csv}: {len(result)} rows up to t = {result.ended_by.time:g} s in {seconds:.2f} s")
        return 0
    print(f"wrote {csv}: {len(result)} rows, {scenario.experiment.n_steps} steps in {seconds:.2f} s")
    return 0


COMMAND = Command("run", "run a scenario (or one FMU alone): DIR/result.csv and DIR/result.png", add_arguments, main)
