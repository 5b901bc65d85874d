"""`orchestrator export SCENARIO --ssp FILE.ssp`: the scenario as an SSP 1.0 archive that other
FMI tools (libcosim, ...) run unchanged. The scenario is validated first; an invalid scenario or
an unwritable path fails with one line per problem and leaves no archive behind."""

from __future__ import annotations

from pathlib import Path

from .errors import UserError
from .prebuild import build_fmus_named_by
from .scenario import load_scenario, parse_cli_value
from .ssp import write_ssp


def add_export_arguments(parser) -> None:
    parser.add_argument("scenario", type=Path, help="scenario file (.toml), or an SSP archive or folder")
    parser.add_argument("--ssp", required=True, type=Path, help="the archive to write (e.g. system.ssp)")
    parser.add_argument("--set", dest="overrides", action="append", default=[], metavar="INSTANCE.NAME=VALUE",
                        help="set a parameter before exporting (repeatable)")


def export_main(args) -> int:
    overrides = {}
    for item in args.overrides:
        name, sep, value = item.partition("=")
        if not sep:
            raise UserError(f"--set {item}: expected INSTANCE.NAME=VALUE")
        overrides[name.strip()] = parse_cli_value(value.strip())
    build_fmus_named_by(args.scenario)  # the archive must carry FMUs built from today's blocks/
    scenario = load_scenario(args.scenario, overrides)
    written = write_ssp(scenario, args.ssp)
    print(f"wrote {written}: {_count(scenario.components, 'component')}, {_count(scenario.connections, 'connection')}")
    return 0


def _count(items, noun: str) -> str:
    return f"{len(items)} {noun}{'' if len(items) == 1 else 's'}"
