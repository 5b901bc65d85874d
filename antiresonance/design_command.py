"""`orchestrator design-cpg SCENARIO --plant P --input u --output phi1 --out DIR`: the RIO + lag
W = k/(1+Ts) that entrains the plant at its measured first anti-resonance (section 4 of the paper
with the measured P(jw)). Registered with the orchestrator's CLI through the entry-point group
`orchestrator.commands` (the orchestrator knows no block by name; this package knows the RIO)."""

from __future__ import annotations

import math
import time
from pathlib import Path

from orchestrator.cli.command import (
    Command,
    add_set_argument,
    add_where_arguments,
    check_where,
    free_for_file,
    output_dir,
)
from orchestrator.cli.frequency_response import band
from orchestrator.cli.validate import add_isolate_argument, isolated_if_asked
from orchestrator.errors import UserError
from orchestrator.files import atomic_write

FILES = ("closed_loop.toml", "unfiltered_loop.toml", "design.md")


def add_arguments(parser) -> None:
    parser.add_argument("scenario", type=Path, help="scenario holding the plant (TOML or SSP)")
    parser.add_argument("--plant", required=True, help="the plant's instance name")
    parser.add_argument("--input", required=True, help="its torque input (driven in the measurement, by the RIO after)")
    parser.add_argument("--output", required=True, help="its output fed back to the RIO (e.g. phi1)")
    parser.add_argument("--out", type=Path, required=True, help="output folder")
    add_isolate_argument(parser)
    parser.add_argument("--response", type=Path, metavar="CSV",
                        help="a frequency_response.csv to design from, instead of measuring")
    parser.add_argument("--band", default="0.5:10", help="measurement band LOW:HIGH in Hz (default 0.5:10)")
    parser.add_argument("--points", type=int, default=25, help="measurement grid points (default 25)")
    parser.add_argument("--peak-torque", type=float, required=True,
                        help="the RIO's peak output 2g, in the input's unit (the paper: 2e-5 N*m)")
    parser.add_argument("--amplitude", type=float,
                        help="measurement sine amplitude (default 4/pi x peak torque: the fundamental of the "
                             "RIO's near-square output, so P is measured where the loop will run)")
    parser.add_argument("--passes", type=int, default=6, help="refinement passes of the dip (default 6)")
    parser.add_argument("--speed", metavar="VARIABLE", help="a plant output whose mean is reported as the speed")
    parser.add_argument("--stop", type=float, default=40.0, help="closed-loop run length in s (default 40)")
    add_set_argument(parser)
    add_where_arguments(parser)


def _check(args) -> None:
    """UserError on bad options; the measurement amplitude defaults to the RIO's fundamental."""
    check_where(args)
    for option, value in (("--amplitude", args.amplitude), ("--peak-torque", args.peak_torque),
                          ("--stop", args.stop)):
        if value is not None and not (math.isfinite(value) and value > 0):
            raise UserError(f"{option} {value}: need a finite value > 0")
    if args.points < 3 or args.passes < 0:
        raise UserError("--points needs at least 3 and --passes 0 or more")
    if args.amplitude is None:
        # harmonic balance uses P at the loop's own amplitude (a swimmer's P changes with its speed)
        args.amplitude = 4 / math.pi * args.peak_torque


def _response(args, scenario, out: Path):
    """(f, H, dip feature, goal, source text): from --response, or measured now (files kept in DIR)."""
    from orchestrator.identify.report import read_mean_csv, read_response_csv

    from .design_loop import fastest_goal, first_dip

    name = f"{args.plant}.{args.output}"
    speed = f"{args.plant}.{args.speed}" if args.speed else None
    if args.response is not None:
        try:
            f, h = read_response_csv(args.response, name)
            speeds = read_mean_csv(args.response, speed) if speed else None
        except (OSError, ValueError) as exc:
            raise UserError(f"--response {args.response}: {exc}") from None
        dip = first_dip(f, h)
        return f, h, dip, fastest_goal(dip.frequency, *(speeds or ())), f"read from {args.response}"
    campaign = _measure(args, scenario, out, name, speed)
    f, h = campaign.response(name)
    dips = [x for x in campaign.features[name] if x.kind == "dip"]
    if not dips:
        raise UserError(f"{name}: no anti-resonance dip measured in {args.band} Hz; widen --band")
    goal = fastest_goal(dips[0].frequency, *campaign.mean(speed)) if speed else fastest_goal(dips[0].frequency)
    return f, h, dips[0], goal, (f"measured: {len(f)} sine experiments, amplitude {args.amplitude:g} "
                                 "(frequency_response.csv)")


def _measure(args, scenario, out: Path, name: str, speed: str | None):
    from orchestrator.cli.frequency_response import placed
    from orchestrator.identify.campaign import grid, run_campaign
    from orchestrator.identify.report import write_campaign
    from orchestrator.identify.sine_runs import sine_experiment

    # the speed is only averaged: the loop's frequency is then chosen for it within the entrainment band
    experiment = sine_experiment(scenario, f"{args.plant}.{args.input}", [name], means=[speed] if speed else [])
    experiment, where = placed(experiment, args)
    with where:
        campaign = run_campaign(experiment, grid(band(args.band), args.points), args.amplitude, None, where,
                                passes=args.passes)
    if campaign.failures:
        raise UserError([f"measurement failed at {m}" for m in sorted(campaign.failures.values())[:3]])
    write_campaign(campaign, out)
    return campaign


def main(args) -> int:
    from orchestrator.formats.overrides import parse_assignments
    from orchestrator.loading import load_scenario

    from .closed_loop import LoopPorts
    from .cpg_design import DesignError
    from .design_loop import aimed_design, design_report

    _check(args)
    scenario = isolated_if_asked(args, load_scenario(args.scenario, parse_assignments(args.set)))
    if args.plant not in scenario.components:
        raise UserError(f"--plant {args.plant}: no such component in {args.scenario}")
    out = output_dir(args.out)
    for name in FILES:
        free_for_file(out / name)
    started = time.perf_counter()
    ports = LoopPorts(args.plant, args.input, args.output, args.speed)
    try:
        f, h, dip, goal, source = _response(args, scenario, out)
        design, runs, tried = aimed_design(f, h, goal, args.peak_torque, scenario, ports, out, args.stop, source)
    except DesignError as exc:
        raise UserError(str(exc)) from None
    report = atomic_write(out / "design.md", design_report(design, goal, dip, runs, ports, source, tried))
    achieved = runs["closed_loop"].frequency_hz
    print(f"anti-resonance {dip.frequency:.6g} Hz; aimed for {goal.frequency:.6g} Hz (harmonic balance at "
          f"{design.predicted_hz:.6g} Hz); achieved "
          f"{achieved:.6g} Hz ({100 * (achieved / dip.frequency - 1):+.2f} %) after {len(tried)} tries; without W "
          f"{runs['unfiltered_loop'].frequency_hz:.6g} Hz; wrote {report} in {time.perf_counter() - started:.1f} s")
    return 0


COMMAND = Command("design-cpg", "design the RIO + lag loop that entrains a plant at its measured first "
                  "anti-resonance: DIR/closed_loop.toml, design.md", add_arguments, main)
