"""`orchestrator reproduce --out DIR [--suite FILE] [--quick]`: run a suite file's entry point.

The orchestrator knows no paper: a suite file names a Python entry point `module:function` and
the files it runs; the function gets the parsed suite, its folder, the output folder and options.
Without --suite, the suite that an installed distribution registers (entry points group
`orchestrator.suites`).
"""

from __future__ import annotations

import importlib
from importlib.metadata import entry_points
from pathlib import Path

from ..errors import UserError
from .command import Command, output_dir

SUITES = "orchestrator.suites"


def add_arguments(parser) -> None:
    parser.add_argument("--out", required=True, type=Path, help="folder for the figures and report.md")
    parser.add_argument("--suite", type=Path, help="suite file (default: the installed suite)")
    parser.add_argument("--quick", action="store_true", help="coarse grids: a few points per figure")
    parser.add_argument("--workers", type=int, default=None, help="worker processes for sweeps (default: all cores)")
    parser.add_argument("--no-progress", action="store_true", help="no progress bars")


def default_suite() -> Path:
    found = list(entry_points(group=SUITES))
    if len(found) != 1:
        names = ", ".join(p.name for p in found) or "none"
        raise UserError(f"--suite is needed: the installed suites are {names}")
    return Path(found[0].load()())


def load_suite(path: Path):
    from ..formats.toml_source import read_toml

    suite, _ = read_toml(path, "suite file")
    entry = suite.get("entry")
    if not isinstance(entry, str) or ":" not in entry:
        raise UserError(f"{path}: key 'entry' must be 'module:function', got {entry!r}")
    module_name, function_name = entry.split(":", 1)
    try:
        function = getattr(importlib.import_module(module_name), function_name)
    except (ImportError, AttributeError) as exc:
        raise UserError(f"{path}: entry {entry!r} cannot be loaded: {exc}") from None
    return suite, function


def main(args) -> int:
    if args.workers is not None and args.workers < 1:
        raise UserError(f"--workers must be >= 1, got {args.workers}")
    suite_path = args.suite or default_suite()
    suite, function = load_suite(suite_path)
    out = output_dir(args.out)
    return function(suite, suite_path.resolve().parent, out, quick=args.quick, workers=args.workers,
                    progress=not args.no_progress)


COMMAND = Command("reproduce", "reproduce a study (the paper by default): figures and DIR/report.md",
                  add_arguments, main)
