"""Build the project FMUs that a scenario or sweep file names, before validation reads them.

Commands call this first so that a fresh clone runs without a separate `orchestrator build`;
FMUs that are not the build output of a blocks/ folder (third-party FMUs) are left alone.
"""

from __future__ import annotations

import sys
from pathlib import Path

from .build import ensure_fresh
from .scenario import fmu_paths
from .sweep_file import sweep_fmu_paths


def build_fmus_named_by(*files: str | Path) -> list[Path]:
    """Rebuild missing or stale FMUs named by scenario or sweep files; one stderr line each."""
    named = [fmu for f in files for fmu in (*fmu_paths(f), *sweep_fmu_paths(f))]
    rebuilt = ensure_fresh(named)
    for fmu in rebuilt:
        print(f"built {fmu}", file=sys.stderr)
    return rebuilt
