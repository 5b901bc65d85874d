"""The result files of one run, and only of that run, in its output folder.

A run writes its files into a fresh private folder of its own (`.run-<pid>-XXXX`, 0700) inside
`--out`, and moves them into `--out` together at the end (`publish`): under an exclusive lock on
the folder (flock), each file is renamed into place and every result file of the set that this
run did not write is removed. So the files in `--out` are always one run's set: two runs into one
`--out` at once leave the set of whichever moved last, never a mix, and a failed run (it moves
its result.json, saying so) leaves no older run's result.csv looking current.

Why a folder of its own and not a lock that refuses the second run: a second run into the same
folder is a normal thing to do (a script rerunning with other values, a user who forgot one still
running); refusing it would turn a harmless overlap into a failure, while a lock held only for
the few renames costs nothing and never waits for long. Why inside `--out` and not beside it:
the same file system (a rename, never a copy), and `--out`'s parent need not be writable
(`--out .`). Files a later step adds (the plot, result.json with the error estimate) are moved in
the same way, only while the set in place is still this run's (`publish(..., only_if_ours=True)`).
A run killed outright leaves its folder; the next run into that `--out` removes it (named with
the process id, removed once that process is gone).
"""

from __future__ import annotations

import contextlib
import os
import re
import shutil
import tempfile
from collections.abc import Iterable, Iterator
from pathlib import Path

from ..files import LEFT_PARTS, remove_left_behind

RESULT_FILES = ("result.csv", "result.mat", "result.png", "result.json")  # the set of one run
STAGING = re.compile(r"\.run-(\d+)-.*")


class RunFolder:
    """`out` (absolute), and this run's folder inside it (made when first asked for)."""

    def __init__(self, out: Path, names: Iterable[str] = RESULT_FILES):
        self.out = Path(os.path.abspath(out))
        self.names = tuple(names)
        self._staging: Path | None = None
        self._ours: dict[str, int] = {}  # name -> inode of the file this run moved into place

    @property
    def staging(self) -> Path:
        if self._staging is None:
            remove_left_behind(self.out, STAGING)  # what killed runs left: their folders, and the
            remove_left_behind(self.out, LEFT_PARTS)  # partial files of runs before these folders
            self._staging = Path(tempfile.mkdtemp(prefix=f".run-{os.getpid()}-", dir=self.out))
        return self._staging

    def publish(self, names: Iterable[str], *, only_if_ours: bool = False) -> bool:
        """Move the staged `names` into `out`, under the folder's lock; unless `only_if_ours`,
        every other result file in `out` is removed (it is not this run's). With `only_if_ours`,
        nothing is moved if the set in place is no longer the one this run moved there; returns
        whether the files were moved. OSError if a rename fails."""
        names = list(names)
        with _locked(self.out):
            if only_if_ours and not self._still_ours():
                return False
            for name in names:
                target = self.out / name
                os.replace(self.staging / name, target)
                self._ours[name] = os.stat(target).st_ino
            if not only_if_ours:
                for name in set(self.names) - set(names):
                    with contextlib.suppress(FileNotFoundError):
                        os.unlink(self.out / name)
                self._ours = {name: self._ours[name] for name in names}
        return True

    def _still_ours(self) -> bool:
        try:
            return bool(self._ours) and all(os.stat(self.out / n).st_ino == ino for n, ino in self._ours.items())
        except OSError:
            return False

    @property
    def published(self) -> bool:
        return bool(self._ours)

    def close(self) -> None:
        """Remove this run's folder (with whatever was left in it)."""
        if self._staging is not None:
            shutil.rmtree(self._staging, ignore_errors=True)
            self._staging = None


@contextlib.contextmanager
def _locked(folder: Path) -> Iterator[None]:
    """An exclusive flock on `folder` (none where the platform or the file system has none)."""
    try:
        import fcntl
    except ImportError:
        yield
        return
    fd = os.open(folder, os.O_RDONLY)
    try:
        with contextlib.suppress(OSError):  # a file system without locks (some NFS): the renames alone
            fcntl.flock(fd, fcntl.LOCK_EX)
        yield
    finally:
        os.close(fd)  # releases the lock
