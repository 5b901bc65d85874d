"""`orchestrator validate FILE [--set k=v ...]`: every problem of a scenario (TOML or SSP) or of a
sweep file and its scenario, at once, nothing run."""

from __future__ import annotations

from pathlib import Path

from .command import Command, add_set_argument, print_notes, print_warnings


def add_arguments(parser) -> None:
    add_scenario_arguments(parser)


def add_scenario_arguments(parser) -> None:
    parser.add_argument("scenario", type=Path,
                        help="scenario file (TOML), an SSP archive or folder, an FMU to run alone, or (validate "
                             "only) a sweep file")
    add_set_argument(parser, "set a parameter or start value (of an FMU alone: NAME=VALUE)")
    add_experiment_arguments(parser)
    parser.add_argument("--input", type=Path, metavar="TABLE", dest="input_table",
                        help="of an FMU alone: a CSV table driving the inputs its columns name (as fmpy simulate "
                             "--input-file; the header's grammar: orchestrator/build/table_csv.py)")
    parser.add_argument("--fmu-tolerance", type=float, metavar="TOL",
                        help="relative tolerance every FMU gets in fmi2SetupExperiment (for its own solver), "
                             "instead of a component's `tolerance` or its DefaultExperiment's")
    parser.add_argument("--kind", choices=("co-simulation", "model-exchange"),
                        help="the FMI interface every FMU runs (as a component's `kind` says; default: "
                             "Co-Simulation where an FMU has it, else Model Exchange, integrated by the master)")
    add_isolate_argument(parser)


def add_isolate_argument(parser) -> None:
    parser.add_argument("--isolate", action="store_true",
                        help='run every FMU in a process of its own (as `isolation = "process"` does for one '
                             "component): an FMU that crashes or hangs ends its run with a message, not the "
                             "command; each FMU step costs some 10-60 us more (docs/isolation.md)")


def isolated_if_asked(args, scenario):
    """The scenario with every FMU isolated where the command line says --isolate."""
    if not getattr(args, "isolate", False):
        return scenario
    from ..validate.interface import with_isolation

    return with_isolation(scenario)


def add_experiment_arguments(parser) -> None:
    for key, what in (("start", "start time"), ("stop", "stop time"), ("step", "communication step")):
        parser.add_argument(f"--{key}", type=float, metavar="SECONDS",
                            help=f"{what}, instead of the scenario's or the FMUs' DefaultExperiment")


def load(args):
    """The scenario of `args.scenario` with `args.set` and the experiment options applied;
    warnings and notes (the defaults taken) printed."""
    from ..formats.overrides import parse_assignments
    from ..loading import load_scenario

    overrides = parse_assignments(args.set)
    experiment = {key: value for key in ("start", "stop", "step") if (value := getattr(args, key, None)) is not None}
    scenario = isolated_if_asked(args, load_scenario(args.scenario, overrides, experiment,
                                                     getattr(args, "fmu_tolerance", None),
                                                     inputs=getattr(args, "input_table", None),
                                                     kind=getattr(args, "kind", None)))
    print_warnings(scenario.warnings)
    print_notes(scenario.notes)
    return scenario


def main(args) -> int:
    from ..formats.sweep_toml import looks_like_sweep

    if args.scenario.suffix == ".toml" and looks_like_sweep(args.scenario):
        return _validate_sweep(args)
    scenario = load(args)
    exp = scenario.experiment
    n = len(scenario.connections)
    inputs = ("", ", linear extrapolation", ", quadratic extrapolation")[int(exp.extrapolation or 0)]
    steps = (f"{exp.n_steps} steps of {exp.step:g} s" if exp.tolerance is None else
             f"steps under control from {exp.step:g} s, tolerance {exp.tolerance:g}")
    print(f"ok: {args.scenario}: {len(scenario.components)} components, {n} connection{'s' * (n != 1)}, "
          f"{steps} ({exp.algorithm}{inputs})")
    return 0



def _validate_sweep(args) -> int:
    from ..errors import UserError
    from ..loading import load_sweep

    if args.set or any(getattr(args, key, None) is not None
                       for key in ("start", "stop", "step", "fmu_tolerance", "input_table")):
        raise UserError("--set, --start, --stop, --step, --fmu-tolerance and --input apply to scenarios; a sweep "
                        "sets its values in [vary], [derive], [constants] and [experiment]")
    sweep = load_sweep(args.scenario)
    print_warnings(sweep.scenario.warnings)
    print_notes(sweep.scenario.notes)
    print(f"ok: {args.scenario}: {len(sweep.variants)} variants of {sweep.scenario.path.name}, "
          f"{len(sweep.metrics)} metrics")
    return 0


COMMAND = Command("validate", "check a scenario or a sweep and report every problem, without running",
                  add_arguments, main)
