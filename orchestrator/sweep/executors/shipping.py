"""FMUs shipped to Dask workers as bytes, stored and looked up by their content digest.

Each worker process keeps them in a private folder it made itself (never one found by name in a
shared temp folder; named with its process id, so that the folder of a worker killed outright is
removed by the next one) and checks a file's bytes against its digest when storing it and again each
time it is looked up, so nothing planted or edited there is ever loaded.
"""

from __future__ import annotations

import hashlib
import shutil
from pathlib import Path

from ...files import atomic_write, process_temporary_dir, sha256_file

_folder: Path | None = None  # this worker's private store, made on first use


def _store() -> Path:
    global _folder
    if _folder is None or not _folder.is_dir():
        _folder = process_temporary_dir("orchestrator-shipped-", remove_at_exit=True)  # a killed worker's: the next's
    return _folder


def store_shipped_file(digest: str, name: str, data: bytes) -> Path:
    if hashlib.sha256(data).hexdigest() != digest:
        raise ValueError(f"shipped file {name}: its bytes do not match digest {digest[:12]}")
    folder = _store() / digest
    folder.mkdir(mode=0o700, exist_ok=True)
    return atomic_write(folder / Path(name).name, data)


def shipped_file(digest: str) -> Path:
    """The verified worker-local copy of a shipped file."""
    folder = _store() / digest
    names = [p for p in folder.iterdir() if not p.name.startswith(".")] if folder.is_dir() else []
    if len(names) != 1:
        raise FileNotFoundError(f"file {digest[:12]} was not shipped to this worker")
    if sha256_file(names[0]) != digest:
        raise FileNotFoundError(f"shipped file {names[0].name} changed on this worker (digest mismatch)")
    return names[0]


def remove_shipped_files() -> None:
    global _folder
    if _folder is not None:
        shutil.rmtree(_folder, ignore_errors=True)
        _folder = None
