"""Unpacking an SSP archive safely: into a new private folder of this process (never a folder
found by name), within limits on entry count, names, total size and compression ratio that are
enforced on the bytes actually inflated, not on what the archive declares (fmi.unpack). The FMUs it
holds are checked too, inflated to nowhere, against the FMU limits and the bytes they took in the
SSP (a small SSP holding a small FMU holding a huge entry is refused here, when it is read, not
when an instance unpacks it). A refused archive leaves nothing."""

from __future__ import annotations

import shutil
import zipfile
import zlib
from pathlib import Path, PurePosixPath

from ..errors import ScenarioError
from ..files import temporary_dir
from ..fmi.unpack import FMU_LIMITS, ArchiveRefused, Limits, extract_archive, register_nested, scan_archive
from .ssp_names import SSD_NAME

MAX_ENTRIES = 10_000
MAX_TOTAL_BYTES = 2 * 2**30  # unpacked
MAX_RATIO = 200  # unpacked bytes per archived byte, per entry and for the archive (zip bombs reach 1000 and more)
SSP_LIMITS = Limits(entries=MAX_ENTRIES, total_bytes=MAX_TOTAL_BYTES, ratio=MAX_RATIO)


def unpack_ssp(archive: Path) -> Path:
    """A new private folder holding the archive's files (removed at process exit)."""
    target = temporary_dir("orchestrator-ssp-")
    try:
        with zipfile.ZipFile(archive) as zf:
            if SSD_NAME not in zf.namelist():
                raise ScenarioError(f"{archive}: archive holds no {SSD_NAME}")
        _check_fmus(archive, target, extract_archive(archive, target, SSP_LIMITS))
    except ScenarioError:
        shutil.rmtree(target, ignore_errors=True)
        raise
    except ArchiveRefused as exc:
        shutil.rmtree(target, ignore_errors=True)
        raise ScenarioError(f"{archive}: {exc}") from None
    except (zipfile.BadZipFile, zlib.error, EOFError, NotImplementedError, RuntimeError, ValueError, OSError) as exc:
        shutil.rmtree(target, ignore_errors=True)
        raise ScenarioError(f"{archive}: broken SSP archive ({_reason(exc)})") from None
    except BaseException:
        shutil.rmtree(target, ignore_errors=True)
        raise
    return target


def _check_fmus(archive: Path, target: Path, sizes: dict[str, int]) -> None:
    """Each FMU of the archive within the FMU limits, its ratio against the bytes it took in the
    SSP; each is then held to those bytes when an instance unpacks it."""
    for name, compressed in sizes.items():
        if not name.lower().endswith(".fmu"):
            continue
        path = target.joinpath(*PurePosixPath(name).parts)
        try:
            scan_archive(path, FMU_LIMITS, origin_bytes=compressed)
        except ArchiveRefused as exc:
            raise ScenarioError(f"{archive}: {name}: {exc}") from None
        except (zipfile.BadZipFile, OSError):
            continue  # not an FMU at all: validation says so where the SSD uses it
        register_nested(path, compressed)


def _reason(exc: BaseException) -> str:
    text = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
    return text[:200]
