"""The `orchestrator` command line: one module per command, listed in `COMMANDS`.

A UserError (bad input) becomes one `error: ...` line per problem on stderr and exit code 2; any
other OrchestratorError one line and exit code 1; Ctrl-C one line and exit code 1. Never a
traceback for any of them.
"""

from __future__ import annotations

import argparse
import importlib
import sys

from ..errors import OrchestratorError, UserError, one_line
from ..signals import stop_signals_raise
from .command import Command

# The commands, in the order `--help` lists them: each is the module of this package of that name
# (hyphens become underscores), holding its `COMMAND`. Imported inside main(), so that Ctrl-C while
# they load is handled like any other.
COMMANDS = ("build", "validate", "run", "sweep", "export", "reproduce")


def commands() -> list[Command]:
    return [importlib.import_module(f".{name.replace('-', '_')}", __name__).COMMAND for name in COMMANDS]


def parser() -> argparse.ArgumentParser:
    top = argparse.ArgumentParser(prog="orchestrator", description="FMI 2.0 co-simulation: run, sweep, export.")
    sub = top.add_subparsers(dest="command", required=True)
    for command in commands():
        p = sub.add_parser(command.name, help=command.help, description=command.help)
        command.add_arguments(p)
        p.set_defaults(main=command.main)
    return top


def main(argv: list[str] | None = None) -> int:
    try:
        stop_signals_raise()
        args = parser().parse_args(argv)
        return int(args.main(args) or 0)
    except UserError as exc:
        for line in exc.problems:
            print(f"error: {one_line(line)}", file=sys.stderr)
        return 2
    except OrchestratorError as exc:
        print(f"error: {one_line(exc)}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print("error: interrupted", file=sys.stderr)
        return 1
