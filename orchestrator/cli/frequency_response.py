"""`orchestrator frequency-response SCENARIO --input I.u --output I.y [...] --out DIR`: sine
experiments on one free input of any FMU; DIR/frequency_response.csv, features.csv, bode.png."""

from __future__ import annotations

import dataclasses
import math
import time
from pathlib import Path

from ..errors import UserError
from .command import (
    Command,
    add_set_argument,
    add_where_arguments,
    check_where,
    free_for_file,
    output_dir,
    print_warnings,
)
from .validate import add_isolate_argument, isolated_if_asked


def band(text: str) -> tuple[float, float]:
    lo, sep, hi = text.partition(":")
    try:
        values = (float(lo), float(hi)) if sep else None
    except ValueError:
        values = None
    if values is None or not all(math.isfinite(v) for v in values) or not 0 < values[0] < values[1]:
        raise UserError(f"--band {text}: expected LOW:HIGH in Hz with 0 < LOW < HIGH, e.g. 0.5:10")
    return values


def add_arguments(parser) -> None:
    parser.add_argument("scenario", type=Path, help="scenario file (TOML), or an SSP archive or folder")
    parser.add_argument("--input", required=True, metavar="INSTANCE.INPUT",
                        help="the free Real input the master drives with the sine")
    parser.add_argument("--output", action="append", required=True, metavar="INSTANCE.VARIABLE",
                        help="a Real variable whose response is measured (repeatable)")
    parser.add_argument("--out", type=Path, required=True, help="output folder")
    add_isolate_argument(parser)
    parser.add_argument("--band", default="0.5:10", help="LOW:HIGH frequencies in Hz (default 0.5:10)")
    parser.add_argument("--points", type=int, default=25, help="grid points, log-spaced (default 25)")
    parser.add_argument("--amplitude", type=float, default=1.0, help="sine amplitude, in the input's unit")
    parser.add_argument("--check-amplitude", type=float, metavar="A2",
                        help="second amplitude for the nonlinearity check (default 2 x amplitude; 0: none)")
    parser.add_argument("--rtol", type=float, default=1e-4,
                        help="relative uncertainty at which a peak's or dip's refinement stops (default 1e-4)")
    parser.add_argument("--max-time", type=float,
                        help="s: the longest run a frequency may take to settle (default 240)")
    parser.add_argument("--passes", type=int, default=6,
                        help="refinement passes per peak or dip, 3 experiments each (default 6; 0: grid only)")
    add_set_argument(parser)
    add_where_arguments(parser)


def _checked(args) -> float:
    check_where(args)
    if args.points < 3:
        raise UserError(f"--points {args.points}: need at least 3")
    if not (math.isfinite(args.amplitude) and args.amplitude > 0):
        raise UserError(f"--amplitude {args.amplitude}: need a finite amplitude > 0")
    second = 2 * args.amplitude if args.check_amplitude is None else args.check_amplitude
    if not (math.isfinite(second) and second >= 0) or second == args.amplitude:
        raise UserError(f"--check-amplitude {second:g}: need a finite value >= 0 other than --amplitude")
    if args.max_time is not None and not (math.isfinite(args.max_time) and args.max_time > 0):
        raise UserError(f"--max-time {args.max_time}: need a finite value > 0 s")
    if args.passes < 0:
        raise UserError(f"--passes {args.passes}: need 0 or more")
    if not (math.isfinite(args.rtol) and args.rtol > 0):
        raise UserError(f"--rtol {args.rtol}: need a finite value > 0")
    return second


def _load(args):
    """The scenario with --set applied; its warnings printed, but for the driven input's 'not connected'."""
    from ..formats.overrides import parse_assignments
    from ..loading import load_scenario

    scenario = isolated_if_asked(args, load_scenario(args.scenario, parse_assignments(args.set)))
    print_warnings(w for w in scenario.warnings if f"input {args.input} is not connected" not in w)
    return scenario


def main(args) -> int:
    from ..identify.campaign import grid, run_campaign
    from ..identify.report import BODE_PNG, FEATURES_CSV, RESPONSE_CSV, write_campaign
    from ..identify.sine_runs import DEFAULT_CRITERIA, sine_experiment

    second = _checked(args)
    frequencies = grid(band(args.band), args.points)
    criteria = dataclasses.replace(DEFAULT_CRITERIA, max_time=args.max_time or DEFAULT_CRITERIA.max_time)
    experiment = sine_experiment(_load(args), args.input, args.output, criteria)
    out = output_dir(args.out)
    for name in (RESPONSE_CSV, FEATURES_CSV, BODE_PNG):
        free_for_file(out / name)
    started = time.perf_counter()
    experiment, where = placed(experiment, args)
    with where:
        campaign = run_campaign(experiment, frequencies, args.amplitude, second or None, where, rtol=args.rtol,
                                passes=args.passes)
    if not campaign.points:
        raise UserError([f"no frequency could be measured: {m}" for m in list(campaign.failures.values())[:3]])
    try:
        write_campaign(campaign, out)
    except OSError as exc:  # a full disk while writing bode.png (or a CSV): one line, not a traceback
        raise UserError(f"{exc.filename or out}: cannot write: {exc.strerror or exc}") from None
    print(f"wrote {out / RESPONSE_CSV}: {len(campaign.points)} frequencies in {time.perf_counter() - started:.1f} s")
    for name, features in campaign.features.items():
        for x in features:
            print(f"{name}: {x.kind} at {x.frequency:.6g} Hz +- {x.uncertainty:.2g} Hz, gain {x.gain:.4g}")
    for line in campaign.notes + sorted(campaign.failures.values()):
        print(f"warning: {line}")
    unsettled = [f for f, r in campaign.points.items() if not r.settled]
    if unsettled:
        print(f"warning: {len(unsettled)} frequencies did not settle (settled = false in the CSV)")
    return 1 if campaign.failures else 0


def placed(experiment, args):
    """(the experiment, its executor) for --workers/--dask: for Dask the FMUs are shipped to the
    workers by digest and the jobs name them so."""
    import dataclasses

    from ..sweep.cache import file_digest
    from ..sweep.executors import executor_for

    components = experiment.scenario.components
    digests = {name: file_digest(c.fmu) for name, c in components.items()}
    if args.dask:
        experiment = dataclasses.replace(experiment, shipped_fmus=digests)
    files = {digests[name]: c.fmu for name, c in components.items()}
    return experiment, executor_for(args.workers, args.dask, files)


COMMAND = Command("frequency-response", "measure the frequency response of FMU outputs to a sine on one input: "
                  "DIR/frequency_response.csv, features.csv, bode.png", add_arguments, main)
