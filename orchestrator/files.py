"""Files the orchestrator writes and folders it keeps: one atomic writer, private folders, digests.

Nothing in a shared or temporary folder is trusted by its name: private folders are created 0700
and checked for owner and mode before each use, and cached files are checked against the digest
that names them before they are used.
"""

from __future__ import annotations

import atexit
import contextlib
import hashlib
import os
import re
import shutil
import stat
import tempfile
from collections.abc import Callable
from pathlib import Path
from typing import BinaryIO

from .errors import UserError

APP_NAME = "antiresonance-swimmer-cosim"


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


UMASK = _umask()


def atomic_write(path: str | os.PathLike, content: bytes | str | Callable[[BinaryIO], None]) -> Path:
    """Write `content` (bytes, text as UTF-8, or a function writing to a binary file) to `path`
    so that a reader sees the old file or the whole new one, never half of it. On any failure,
    KeyboardInterrupt included, the temporary file is removed and `path` is untouched. The file
    gets the user's umask, as a plain open() would give it."""
    path = Path(path)
    _clear_once(path.parent, LEFT_PARTS)  # a listing per folder and process, not per write
    fd, temporary = tempfile.mkstemp(prefix=f".{path.name}.{os.getpid()}-", suffix=".part", dir=path.parent)
    try:
        with os.fdopen(fd, "wb") as out:
            if callable(content):
                content(out)
            else:
                out.write(content.encode("utf-8") if isinstance(content, str) else content)
        os.chmod(temporary, 0o666 & ~UMASK)
        os.replace(temporary, path)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(temporary)
        raise
    return path


def sha256_file(path: str | os.PathLike) -> str:
    digest = hashlib.sha256()
    with open(path, "rb") as source:
        for block in iter(lambda: source.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


def user_cache_root() -> Path:
    """The per-user cache folder (ORCHESTRATOR_CACHE, else the platform's user cache folder)."""
    configured = os.environ.get("ORCHESTRATOR_CACHE")
    if configured:
        return Path(configured)
    import platformdirs

    return Path(platformdirs.user_cache_dir(APP_NAME, appauthor=False))


def private_dir(path: str | os.PathLike) -> Path:
    """`path` as a folder only this user can enter: created 0700 if missing, else checked to be a
    real folder (not a link) owned by this user with no group or other access."""
    path = Path(path)
    try:
        path.mkdir(mode=0o700, parents=True, exist_ok=True)
        info = os.lstat(path)
    except OSError as exc:
        raise UserError(f"{path}: cannot create the private folder: {exc.strerror or exc}") from None
    if not stat.S_ISDIR(info.st_mode):
        found = "a link" if stat.S_ISLNK(info.st_mode) else "a file"
        raise UserError(f"{path}: expected a private folder, found {found}; remove it")
    if info.st_uid != os.getuid() or info.st_mode & 0o077:
        raise UserError(f"{path}: folder is not private (owner uid {info.st_uid}, mode {stat.S_IMODE(info.st_mode):o});"
                        " refusing to use it: remove it, or set ORCHESTRATOR_CACHE to a folder of your own")
    return path


def temporary_dir(prefix: str) -> Path:
    """A new private folder (0700, made by this process) removed when the process exits."""
    folder = Path(tempfile.mkdtemp(prefix=prefix))
    atexit.register(shutil.rmtree, folder, True)
    return folder


# what a process killed outright (kill -9, a power cut) leaves: named with its process id
LEFT_PARTS = re.compile(r"\..+\.(\d+)-[^.]*\.part")  # atomic_write's temporary files
_cleared: set[tuple[Path, str]] = set()  # (folder, pattern) already cleared by this process


# the temporary folders named with their process id: an instance's unzipped FMU, a sweep's scratch
# (its workers' unzipped FMUs), a Dask worker's shipped FMUs, a local Dask cluster's folder; any of
# them a killed process left is removed by the next process that makes one of these (a run, a sweep)
PROCESS_PREFIXES = ("fmu-", "orchestrator-sweep-", "orchestrator-shipped-", "orchestrator-dask-")


def _left_pattern(prefix: str) -> re.Pattern:
    return re.compile(re.escape(prefix) + r"(\d+)-.*")


def process_temporary_dir(prefix: str, remove_at_exit: bool = False) -> Path:
    """A new private temporary folder named `<prefix><pid>-...` (with `remove_at_exit`, removed
    when the process exits); what a killed process (of this user, now gone) left under that name
    or another of PROCESS_PREFIXES is removed first (once per process and folder)."""
    folder = Path(tempfile.gettempdir())
    for known in dict.fromkeys((prefix, *PROCESS_PREFIXES)):
        _clear_once(folder, _left_pattern(known))
    made = Path(tempfile.mkdtemp(prefix=f"{prefix}{os.getpid()}-", dir=folder))
    if remove_at_exit:
        atexit.register(shutil.rmtree, made, True)
    return made


def remove_left_by_the_dead() -> None:
    """Now (not once per process): every PROCESS_PREFIXES folder whose process is gone, as after
    stopping worker processes that were killed."""
    for known in PROCESS_PREFIXES:
        remove_left_behind(Path(tempfile.gettempdir()), _left_pattern(known))


def _clear_once(folder: Path, pattern: re.Pattern) -> None:
    if (folder, pattern.pattern) not in _cleared:  # what dies later is the next process's to clear
        _cleared.add((folder, pattern.pattern))
        remove_left_behind(folder, pattern)


def remove_left_behind(folder: Path, pattern: re.Pattern) -> None:
    """Remove the entries of `folder` whose name `pattern` matches, that are this user's, and
    whose process (the pattern's group 1) is gone."""
    try:
        entries = [(e, m) for e in os.scandir(folder) if (m := pattern.fullmatch(e.name))]
    except OSError:
        return
    for entry, match in entries:
        if _alive(int(match.group(1))):
            continue
        with contextlib.suppress(OSError):
            if entry.stat(follow_symlinks=False).st_uid != os.getuid():
                continue
            if entry.is_dir(follow_symlinks=False):
                shutil.rmtree(entry.path, ignore_errors=True)
            else:
                os.unlink(entry.path)


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # another user's process
        return True
    return True


def prune_cache(folder: Path, keep: int, current: Path | None = None) -> None:
    """Keep the `keep` most recently used entries of a cache folder (this user's; `current` always
    stays): a cache that grows with every new input is bounded."""
    try:
        entries = [e for e in os.scandir(folder) if e.is_dir(follow_symlinks=False)
                   and e.stat(follow_symlinks=False).st_uid == os.getuid()]
    except OSError:
        return
    entries.sort(key=lambda e: e.stat(follow_symlinks=False).st_mtime_ns, reverse=True)
    for entry in entries[keep:]:
        if current is None or Path(entry.path) != Path(current):
            shutil.rmtree(entry.path, ignore_errors=True)
