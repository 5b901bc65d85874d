"""`orchestrator reproduce`: run a suite file's entry point (the paper suite by default).

The orchestrator knows no paper: a suite file names a Python entry point `module:function` and
the files it runs; the function gets the parsed suite, its folder, the output folder and options.
"""

from __future__ import annotations

import importlib
import tomllib
from pathlib import Path

from .errors import UserError
from .output_dir import ensure_output_dir

DEFAULT_SUITE = Path(__file__).resolve().parents[1] / "scenarios" / "paper_suite.toml"


def add_reproduce_arguments(parser) -> None:
    parser.add_argument("--out", required=True, type=Path, help="folder for the figures and report.md")
    parser.add_argument("--suite", type=Path, default=DEFAULT_SUITE, help="suite file (default: the paper suite)")
    parser.add_argument("--quick", action="store_true", help="coarse grids: a few points per figure")
    parser.add_argument("--workers", type=int, default=None, help="worker processes for sweeps (default: all cores)")
    parser.add_argument("--no-progress", action="store_true", help="no progress bars")


def load_suite(path: Path) -> tuple[dict, callable]:
    try:
        suite = tomllib.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise UserError(f"{path}: suite file not found") from None
    except tomllib.TOMLDecodeError as exc:
        raise UserError(f"{path}: {exc}") from None
    entry = suite.get("entry")
    if not isinstance(entry, str) or ":" not in entry:
        raise UserError(f"{path}: key 'entry' must be 'module:function', got {entry!r}")
    module_name, function_name = entry.split(":", 1)
    try:
        function = getattr(importlib.import_module(module_name), function_name)
    except (ImportError, AttributeError) as exc:
        raise UserError(f"{path}: entry {entry!r} cannot be loaded: {exc}") from None
    return suite, function


def reproduce_main(args) -> int:
    if args.workers is not None and args.workers < 1:
        raise UserError(f"--workers must be >= 1, got {args.workers}")
    suite, function = load_suite(args.suite)
    out = ensure_output_dir(args.out)
    return function(suite, args.suite.resolve().parent, out, quick=args.quick, workers=args.workers,
                    progress=not args.no_progress)
