"""`orchestrator validate FILE [--set k=v ...]`: every problem of a scenario (TOML or SSP) or of a
sweep file and its scenario, at once, nothing run."""

from __future__ import annotations

from pathlib import Path

from .command import Command, add_set_argument, print_warnings


def add_arguments(parser) -> None:
    parser.add_argument("scenario", type=Path, help="scenario file (TOML), an SSP archive or folder, or a sweep file")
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
    from ..formats.sweep_toml import looks_like_sweep

    if args.scenario.suffix == ".toml" and looks_like_sweep(args.scenario):
        return _validate_sweep(args)
    scenario = load(args)
    exp = scenario.experiment
    n = len(scenario.connections)
    print(f"ok: {args.scenario}: {len(scenario.components)} components, {n} connection{'s' * (n != 1)}, "
          f"{exp.n_steps} steps of {exp.step:g} s ({exp.algorithm})")
    return 0



def _validate_sweep(args) -> int:
    from ..errors import UserError
    from ..loading import load_sweep

    if args.set:
        raise UserError("--set applies to scenarios; a sweep sets its values in [vary], [derive] and [constants]")
    sweep = load_sweep(args.scenario)
    print_warnings(sweep.scenario.warnings)
    print(f"ok: {args.scenario}: {len(sweep.variants)} variants of {sweep.scenario.path.name}, "
          f"{len(sweep.metrics)} metrics")
    return 0


COMMAND = Command("validate", "check a scenario or a sweep and report every problem, without running",
                  add_arguments, main)
