"""`orchestrator build [--blocks DIR --out DIR] [--force]`: block scripts -> reproducible FMUs.

Without --blocks: every FMU library that installed distributions register (the paper's blocks
into the checkout's fmus/, or a per-user folder when installed from a wheel)."""

from __future__ import annotations

from pathlib import Path

from ..errors import UserError
from .command import Command


def add_arguments(parser) -> None:
    parser.add_argument("--blocks", type=Path, help="a folder of block scripts (default: every registered library)")
    parser.add_argument("--out", type=Path, help="where the FMUs go (default: the library's folder; with --blocks, "
                                                 "the fmus/ folder beside it)")
    parser.add_argument("--force", action="store_true", help="rebuild even the FMUs that are up to date")


def main(args) -> int:
    from ..build import FmuLibrary, libraries

    if args.blocks is not None:
        out = args.out or args.blocks.resolve().parent / "fmus"
        targets = [FmuLibrary(args.blocks.name, args.blocks, out)]
    else:
        targets = list(libraries().values())
        if args.out is not None:
            targets = [FmuLibrary(t.name, t.blocks, args.out) for t in targets]
        if not targets:
            raise UserError("no FMU library is installed; give --blocks DIR")
    for library in targets:
        for outcome in library.build_all(args.force):
            print(f"{'built' if outcome.built else 'up to date':<10}  {_shown(outcome.path)}")
    return 0


def _shown(path: Path) -> str:
    try:
        return str(path.resolve().relative_to(Path.cwd()))
    except ValueError:
        return str(path)


COMMAND = Command("build", "build block scripts into FMUs (skips what is up to date)", add_arguments, main)
