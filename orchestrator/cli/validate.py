"""`orchestrator validate SCENARIO [--set k=v ...]`: every problem at once, nothing run."""

from __future__ import annotations

from pathlib import Path

from .command import Command, add_set_argument, print_warnings


def add_arguments(parser) -> None:
    parser.add_argument("scenario", type=Path, help="scenario file (TOML), or an SSP archive or folder")
    add_set_argument(parser)


def load(args):
    """The scenario of `args.scenario` with `args.set` applied; warnings printed."""
    from ..formats.overrides import parse_assignments
    from ..loading import load_scenario

    overrides = parse_assignments(args.set)
    scenario = load_scenario(args.scenario, overrides)
    print_warnings(scenario.warnings)
    return scenario


def main(args) -> int:
    scenario = load(args)
    exp = scenario.experiment
    print(f"ok: {args.scenario}: {len(scenario.components)} components, {len(scenario.connections)} connections, "
          f"{exp.n_steps} steps of {exp.step:g} s ({exp.algorithm})")
    return 0


COMMAND = Command("validate", "check a scenario and report every problem, without running", add_arguments, main)
