"""The output folder of a command, made (or found unwritable) before any work is done."""

from __future__ import annotations

import os
from pathlib import Path

from .errors import UserError


def ensure_output_dir(path: str | Path, option: str = "--out") -> Path:
    """Create `path` if needed; a folder that cannot be made or written is a one-line UserError."""
    path = Path(path)
    try:
        path.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise UserError(f"{option} {path}: cannot create the folder: {exc.strerror or exc}") from None
    if not os.access(path, os.W_OK | os.X_OK):
        raise UserError(f"{option} {path}: the folder is not writable")
    return path
