"""Unpacking an SSP archive safely: into a new private folder of this process (never a folder
found by name), within limits on entry count, total size and compression ratio that are enforced
on the bytes actually inflated, not on what the archive declares. A refused archive leaves nothing."""

from __future__ import annotations

import shutil
import stat
import zipfile
import zlib
from pathlib import Path, PurePosixPath

from ..errors import ScenarioError
from ..files import temporary_dir
from .ssp_names import SSD_NAME

MAX_ENTRIES = 10_000
MAX_TOTAL_BYTES = 2 * 2**30  # unpacked
MAX_RATIO = 200  # unpacked bytes per archived byte, per entry (zip bombs reach 1000 and more)
CHUNK = 1 << 20


def unpack_ssp(archive: Path) -> Path:
    """A new private folder holding the archive's files (removed at process exit)."""
    target = temporary_dir("orchestrator-ssp-")
    try:
        with zipfile.ZipFile(archive) as zf:
            members = _checked_members(archive, zf)
            total = 0
            for info in members:
                total = _extract(archive, zf, info, target, total)
    except ScenarioError:
        shutil.rmtree(target, ignore_errors=True)
        raise
    except (zipfile.BadZipFile, zlib.error, EOFError, NotImplementedError, RuntimeError, ValueError, OSError) as exc:
        shutil.rmtree(target, ignore_errors=True)
        raise ScenarioError(f"{archive}: broken SSP archive ({_reason(exc)})") from None
    except BaseException:
        shutil.rmtree(target, ignore_errors=True)
        raise
    return target


def _reason(exc: BaseException) -> str:
    text = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
    return text[:200]


def _checked_members(archive: Path, zf: zipfile.ZipFile) -> list[zipfile.ZipInfo]:
    members = zf.infolist()
    if len(members) > MAX_ENTRIES:
        raise ScenarioError(f"{archive}: {len(members)} entries, more than the {MAX_ENTRIES} an SSP archive may hold")
    if SSD_NAME not in {m.filename for m in members}:
        raise ScenarioError(f"{archive}: archive holds no {SSD_NAME}")
    for info in members:
        name = PurePosixPath(info.filename)
        if info.flag_bits & 0x1:
            raise ScenarioError(f"{archive}: entry {info.filename!r} is encrypted")
        if stat.S_ISLNK(info.external_attr >> 16):
            raise ScenarioError(f"{archive}: entry {info.filename!r} is a symbolic link")
        if name.is_absolute() or ".." in name.parts or "\\" in info.filename or ":" in info.filename:
            raise ScenarioError(f"{archive}: entry {info.filename!r} points outside the archive")
    return members


def _extract(archive: Path, zf: zipfile.ZipFile, info: zipfile.ZipInfo, target: Path, total: int) -> int:
    destination = target.joinpath(*PurePosixPath(info.filename).parts)
    if info.is_dir():
        destination.mkdir(parents=True, exist_ok=True)
        return total
    destination.parent.mkdir(parents=True, exist_ok=True)
    limit = max(CHUNK, MAX_RATIO * max(info.compress_size, 1))
    written = 0
    with zf.open(info) as source, open(destination, "wb") as out:
        while block := source.read(CHUNK):
            written += len(block)
            total += len(block)
            if written > limit:
                raise ScenarioError(f"{archive}: entry {info.filename!r} inflates more than {MAX_RATIO} times "
                                    "(a zip bomb?)")
            if total > MAX_TOTAL_BYTES:
                raise ScenarioError(f"{archive}: unpacks to more than {MAX_TOTAL_BYTES >> 30} GiB")
            out.write(block)
    return total
