"""What this distribution registers with the orchestrator: its FMU library and its paper suite.

The block sources are the package `antiresonance.blocks` (the repository's blocks/). In a checkout
their FMUs are built into the repository's fmus/; installed from a wheel, into a private per-user
folder (ORCHESTRATOR_CACHE, else the platform's user cache folder), one per package version.
"""

from __future__ import annotations

from importlib.metadata import PackageNotFoundError, version
from pathlib import Path

import antiresonance.blocks
import antiresonance.scenarios
from orchestrator.build import FmuLibrary
from orchestrator.files import private_dir, user_cache_root

NAME = "antiresonance"
DISTRIBUTION = "antiresonance-swimmer-cosim"


def _checkout_root(blocks: Path) -> Path | None:
    root = blocks.parent
    return root if (root / "pyproject.toml").is_file() and (root / "orchestrator").is_dir() else None


def library() -> FmuLibrary:
    blocks = Path(antiresonance.blocks.__file__).resolve().parent
    root = _checkout_root(blocks)
    if root is not None:
        return FmuLibrary(NAME, blocks, root / "fmus")
    try:
        release = version(DISTRIBUTION)
    except PackageNotFoundError:
        release = "unknown"
    return FmuLibrary(NAME, blocks, private_dir(user_cache_root() / "fmus" / f"{NAME}-{release}"))


def paper_suite() -> Path:
    """The suite file `orchestrator reproduce` runs by default."""
    return Path(antiresonance.scenarios.__file__).resolve().parent / "paper_suite.toml"
