"""The `orchestrator` command line. Each subcommand NAME lives in a module of this package that
provides `add_NAME_arguments(parser)` and `NAME_main(args) -> int` (exit code)."""

from __future__ import annotations

import argparse
import importlib
import sys

from .errors import OrchestratorError, UserError

# subcommand -> (module, one-line help)
COMMANDS = {
    "build": ("orchestrator.build", "build blocks/ into fmus/ (skips what is up to date)"),
    "validate": ("orchestrator.cmd_run", "check a scenario file and report every problem, without running"),
    "run": ("orchestrator.cmd_run", "run a scenario: DIR/result.csv and DIR/result.png"),
    "reproduce": ("orchestrator.cmd_reproduce", "reproduce the paper: figures and DIR/report.md"),
    "export": ("orchestrator.cmd_export", "write a scenario as an SSP 1.0 archive for other FMI tools"),
    "sweep": ("orchestrator.cmd_sweep", "run a parameter sweep: DIR/summary.csv, one row per variant"),
}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="orchestrator", description=__doc__)
    sub = parser.add_subparsers(dest="command", required=True)
    for name, (module_name, help_text) in COMMANDS.items():
        p = sub.add_parser(name, help=help_text)
        p.set_defaults(module_name=module_name)
        module = importlib.import_module(module_name)
        getattr(module, f"add_{name}_arguments")(p)
    args = parser.parse_args(argv)
    module = importlib.import_module(args.module_name)
    try:
        return int(getattr(module, f"{args.command}_main")(args) or 0)
    except UserError as exc:
        for line in exc.problems:
            print(f"error: {line}", file=sys.stderr)
        return 2
    except OrchestratorError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
