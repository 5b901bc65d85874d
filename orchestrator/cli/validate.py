"""`orchestrator validate SCENARIO [--set k=v ...]`: every problem at once, nothing run."""

from __future__ import annotations

from pathlib import Path

from .command import Command, add_set_argument, print_warnings


def add_arguments(parser) -> None:
    add_scenario_arguments(parser)


def add_scenario_arguments(parser) -> None:
    parser.add_argument("scenario", type=Path,
                        help="scenario file (TOML), an SSP archive or folder, or an FMU to run alone")
    add_set_argument(parser, "set a parameter or start value (of an FMU alone: NAME=VALUE)")
    for key, what in (("start", "start time"), ("stop", "stop time"), ("step", "communication step")):
        parser.add_argument(f"--{key}", type=float, metavar="SECONDS",
                            help=f"{what}, instead of the scenario's or the FMUs' DefaultExperiment")


def load(args):
    """The scenario of `args.scenario` with `args.set` and the experiment options applied;
    warnings printed."""
    from ..formats.overrides import parse_assignments
    from ..loading import load_scenario

    overrides = parse_assignments(args.set)
    experiment = {key: value for key in ("start", "stop", "step") if (value := getattr(args, key, None)) is not None}
    scenario = load_scenario(args.scenario, overrides, experiment)
    print_warnings(scenario.warnings)
    return scenario


def main(args) -> int:
    scenario = load(args)
    exp = scenario.experiment
    print(f"ok: {args.scenario}: {len(scenario.components)} components, {len(scenario.connections)} connections, "
          f"{exp.n_steps} steps of {exp.step:g} s ({exp.algorithm})")
    return 0


COMMAND = Command("validate", "check a scenario and report every problem, without running", add_arguments, main)
