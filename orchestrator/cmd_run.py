"""`orchestrator validate SCENARIO` and `orchestrator run SCENARIO --out DIR [--set k=v ...] [--no-plot]`."""

from __future__ import annotations

import sys
import time
from pathlib import Path

from .errors import ScenarioError, UserError
from .master import run
from .output_dir import ensure_output_dir
from .prebuild import build_fmus_named_by
from .scenario import Scenario, load_scenario, parse_cli_value


def add_validate_arguments(parser) -> None:
    parser.add_argument("scenario", type=Path, help="scenario file (TOML)")
    _add_set_argument(parser)


def add_run_arguments(parser) -> None:
    parser.add_argument("scenario", type=Path, help="scenario file (TOML)")
    parser.add_argument("--out", type=Path, required=True, help="output folder: result.csv, result.png")
    _add_set_argument(parser)
    parser.add_argument("--no-plot", action="store_true", help="do not write result.png")


def validate_main(args) -> int:
    scenario = _load(args)
    exp = scenario.experiment
    print(f"ok: {args.scenario}: {len(scenario.components)} components, {len(scenario.connections)} connections, "
          f"{exp.n_steps} steps of {exp.step:g} s ({exp.algorithm})")
    return 0


def run_main(args) -> int:
    scenario = _load(args)
    ensure_output_dir(args.out)
    started = time.perf_counter()
    result = run(scenario)
    seconds = time.perf_counter() - started
    try:
        csv = result.to_csv(args.out / "result.csv")
    except OSError as exc:
        raise UserError(f"{args.out / 'result.csv'}: cannot write: {exc.strerror or exc}") from None
    if not args.no_plot and len(result) > 1:
        from .plot import plot_result  # matplotlib only when a plot is wanted

        plot_result(result, args.out / "result.png", title=scenario.description or scenario.path.name)
    if result.stopped is not None:
        print(f"wrote {csv} ({len(result)} rows computed before the stop)")
        raise result.stopped
    print(f"wrote {csv}: {len(result)} rows, {scenario.experiment.n_steps} steps in {seconds:.2f} s")
    return 0


def _add_set_argument(parser) -> None:
    parser.add_argument("--set", action="append", default=[], metavar="INSTANCE.NAME=VALUE",
                        help="set a parameter or input start value (repeatable)")


def _load(args) -> Scenario:
    overrides, problems = {}, []
    for item in args.set:
        key, sep, value = item.partition("=")
        if not sep or not key.strip():
            problems.append(f"--set {item}: expected instance.name=value")
        else:
            overrides[key.strip()] = parse_cli_value(value.strip())
    if problems:
        raise ScenarioError(problems)
    build_fmus_named_by(args.scenario)
    scenario = load_scenario(args.scenario, overrides)
    for line in scenario.warnings:
        print(f"warning: {line}", file=sys.stderr)
    return scenario
