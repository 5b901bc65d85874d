"""Building one block into a reproducible FMU.

pythonfmu writes a random GUID and a timestamp; here the GUID is a hash of everything that goes
into the FMU and the archive is rewritten with sorted entries and fixed dates, so the same sources
give the same bytes and the GUID tells whether an existing FMU is up to date.
"""

from __future__ import annotations

import os
import re
import shutil
import subprocess
import sys
import tempfile
import zipfile
from dataclasses import dataclass
from pathlib import Path

from ..errors import BuildError, UserError
from ..files import atomic_write
from ..fmi.fmu_archive import MAX_DESCRIPTION_BYTES
from ..fmi.unpack import read_entries, read_entry
from .blocks import BUILD_OPTIONS, Block, find_blocks
from .bytecode import pyc_bytes, pyc_entry
from .model_description import declare_bounds, declare_dependencies, declare_units

ZIP_DATE = (1980, 1, 1, 0, 0, 0)  # the earliest date a zip entry can hold
GUID_ATTRIBUTE = re.compile(rb'guid="[^"]*"')
DATE_ATTRIBUTE = re.compile(rb' generationDateAndTime="[^"]*"')


@dataclass(frozen=True)
class BuildOutcome:
    name: str
    path: Path
    built: bool  # False: it was up to date


def fmu_guid(fmu: Path) -> str | None:
    """The GUID in an FMU's modelDescription.xml; None if the file is missing or not an FMU."""
    try:
        match = GUID_ATTRIBUTE.search(read_entry(fmu, "modelDescription.xml", MAX_DESCRIPTION_BYTES))
    except (OSError, KeyError, zipfile.BadZipFile):
        return None
    return match.group()[6:-1].decode() if match else None


def _run_pythonfmu(block: Block, dest: Path) -> Path:
    # absolute: pythonfmu runs in `dest`, and the folders may be given relative to this process's
    command = [sys.executable, "-m", "pythonfmu", "build", "-f", str(block.script.resolve()),
               "-d", str(dest.resolve()), *BUILD_OPTIONS, *(str(path.resolve()) for path in block.bundled)]
    # a fresh interpreter: the build imports the script, which must not land in this process's module cache
    env = {**os.environ, "PYTHONDONTWRITEBYTECODE": "1"}
    done = subprocess.run(command, cwd=dest, env=env, capture_output=True, encoding="utf-8", errors="replace")
    raw = dest / f"{block.name}.fmu"
    if done.returncode != 0 or not raw.is_file():
        lines = (done.stderr or done.stdout).strip().splitlines() or [f"exit code {done.returncode}, no FMU"]
        raise BuildError(f"{block.script}: pythonfmu build failed: {lines[-1]}")
    return raw


def _normalise(raw: Path, target, block: Block) -> None:
    """Rewrite pythonfmu's archive: our GUID, no timestamp, declared dependencies, compiled
    bytecode of its Python files, sorted entries, fixed dates and modes, units from the descriptions."""
    entries = read_entries(raw)  # within the FMU limits
    xml, found = GUID_ATTRIBUTE.subn(f'guid="{block.guid}"'.encode(), entries["modelDescription.xml"], count=1)
    if not found:
        raise BuildError(f"{raw.name}: modelDescription.xml has no guid attribute")
    xml = DATE_ATTRIBUTE.sub(b"", xml, count=1)
    if block.feedthrough is not None:
        xml = declare_dependencies(xml, block)
    entries["modelDescription.xml"] = declare_bounds(declare_units(xml), block)
    for name, data in list(entries.items()):
        if name.startswith("resources/") and (cached := pyc_entry(name)) and (pyc := pyc_bytes(name, data)):
            entries[cached] = pyc
    with zipfile.ZipFile(target, "w") as out:
        for name in sorted(entries):
            info = zipfile.ZipInfo(name, date_time=ZIP_DATE)
            info.create_system, info.external_attr = 3, 0o644 << 16  # unix, rw-r--r--
            out.writestr(info, entries[name], compress_type=zipfile.ZIP_DEFLATED, compresslevel=9)


def build_block(block: Block, out_dir: Path, force: bool = False) -> BuildOutcome:
    """Build block into out_dir/<name>.fmu unless an up-to-date one is there (or force)."""
    out_dir = Path(out_dir)
    target = out_dir / f"{block.name}.fmu"
    guid = block.guid
    if not force and fmu_guid(target) == guid:
        return BuildOutcome(block.name, target, built=False)
    try:
        out_dir.mkdir(parents=True, exist_ok=True)
        work = Path(tempfile.mkdtemp(prefix=".build-", dir=out_dir))
    except OSError as exc:
        raise UserError(f"{out_dir}: cannot create the output folder: {exc.strerror or exc}") from None
    try:
        raw_dir = work / "pythonfmu"
        raw_dir.mkdir()
        raw = _run_pythonfmu(block, raw_dir)
        try:  # atomic: a concurrent reader sees the old or the new FMU
            atomic_write(target, lambda out: _normalise(raw, out, block))
        except (OSError, zipfile.BadZipFile) as exc:
            raise BuildError(f"{block.script}: cannot write {target.name}: {exc}") from None
    finally:
        shutil.rmtree(work, ignore_errors=True)
    return BuildOutcome(block.name, target, built=True)


def build_blocks(blocks_dir: Path, out_dir: Path, force: bool = False) -> list[BuildOutcome]:
    """Build every block of blocks_dir into out_dir (skipping those up to date unless `force`)."""
    return [build_block(block, Path(out_dir), force) for block in find_blocks(Path(blocks_dir))]
