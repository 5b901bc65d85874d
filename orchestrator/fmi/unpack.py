"""Unpacking archives within limits: FMUs (each instance's unzip folder), the FMUs inside SSP
archives, SSP archives themselves (formats.ssp_archive) and what the build reads back from FMUs.

The limits are enforced on the bytes actually inflated, counted as they stream, never on what the
archive's headers declare: the entries are inflated here (stored or deflate, the methods FMI and
SSP allow), chunk by chunk, with the compressed bytes each chunk consumed counted exactly, so a zip
bomb is stopped after about `slack` bytes, not after its declared size or `ratio` times its
compressed size. An archive is refused for
- more than `entries` entries, or entries whose data overlap (one compressed stream listed many times);
- a name that is absolute, has a drive, `..`, a NUL or (for SSPs) a backslash, or is listed twice
  with different contents (an identical copy is unpacked once); FMUs' backslashes are taken as
  separators, as check_archive reads them; an entry to unpack that is a symbolic link;
- an entry inflating more than `ratio` times the compressed bytes it consumed (beyond `slack`),
  an archive more than `ratio` times its size (for an FMU inside an SSP: the size it had in the SSP,
  the bytes the user gave), or more than `total_bytes` in all;
- an encrypted entry, another compression method, a broken stream, a CRC or size that does not match.
Each refusal is an ArchiveRefused whose message is one line, without the archive's path (the
caller names the archive)."""

from __future__ import annotations

import contextlib
import stat
import struct
import zipfile
import zlib
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path, PurePosixPath
from typing import BinaryIO

MiB = 2**20


@dataclass(frozen=True)
class Limits:
    entries: int
    total_bytes: int  # inflated, over the whole archive
    ratio: int        # inflated bytes per compressed byte, per entry and over the whole archive
    slack: int = MiB  # what an entry or an archive may inflate beyond `ratio` times its compressed bytes
    backslashes: bool = False  # True: a backslash in a name is a separator (FMUs); False: refused


# FMUs: zip64 allows more entries, but 65535 is the plain zip format's most, and tools' FMUs with
# embedded libraries hold a few thousand; 2 GiB as for SSPs (large resources do exist); the ratio
# of the SSP limits: a binary deflates 3-5 times, text 5-20 times, only filler more than 200 times
FMU_LIMITS = Limits(entries=65_535, total_bytes=2 * 2**30, ratio=200, backslashes=True)
CHUNK_IN = 16 * 1024    # compressed bytes fed at a time
CHUNK_OUT = 256 * 1024  # inflated bytes taken at a time: a refusal comes at most this late
METHODS = {zipfile.ZIP_STORED: "stored", zipfile.ZIP_DEFLATED: "deflate"}
LOCAL_HEADER = struct.Struct("<4s2B4HL2L2H")


class ArchiveRefused(zipfile.BadZipFile):
    """The archive breaks a limit or is damaged; the message is one line without its path. A
    BadZipFile: the callers' handling of a damaged archive is the right one for it too."""


def _size(n: int) -> str:
    return f"{n >> 30} GiB" if n >= 2**30 and n % 2**30 == 0 else f"{n / MiB:g} MiB"


# ---- names --------------------------------------------------------------------------------------
def entry_name(info: zipfile.ZipInfo, limits: Limits) -> str:
    """The entry's name as it is unpacked (backslashes as separators where `limits` allows them);
    ArchiveRefused if it could point outside the folder."""
    raw = info.filename
    name = raw.replace("\\", "/") if limits.backslashes else raw
    path = PurePosixPath(name)
    why = ("an empty name" if not name else "a NUL" if "\0" in name else "an absolute path" if path.is_absolute()
           else "'..'" if ".." in path.parts else "a backslash" if "\\" in name else "a drive" if ":" in name else "")
    if why:
        raise ArchiveRefused(f"entry {raw!r} points outside the archive ({why})")
    return path.as_posix() + ("/" if name.endswith("/") else "")


def _unpackable(info: zipfile.ZipInfo, name: str) -> None:
    """Refuse an entry that is to be unpacked (not one left packed: another platform's binaries
    may hold links) if it is a symbolic link or encrypted."""
    if info.create_system == 3 and stat.S_ISLNK(info.external_attr >> 16):
        raise ArchiveRefused(f"entry {name!r} is a symbolic link")
    if info.flag_bits & 0x1:
        raise ArchiveRefused(f"entry {name!r} is encrypted")


def checked_entries(zf: zipfile.ZipFile, limits: Limits) -> list[tuple[zipfile.ZipInfo, str]]:
    """Every entry with the name it is unpacked as, once the archive's list passes the limits on
    entries and names, and no two entries share their data."""
    infos = zf.infolist()
    if len(infos) > limits.entries:
        raise ArchiveRefused(f"{len(infos)} entries, more than the {limits.entries} allowed")
    named: list[tuple[zipfile.ZipInfo, str]] = []
    seen: dict[str, tuple[bool, int, int]] = {}
    for info in infos:
        name = entry_name(info, limits)
        key, what = name.rstrip("/"), (name.endswith("/"), info.CRC, info.file_size)
        if key in seen and seen[key] != what:
            raise ArchiveRefused(f"entry {key!r} is in the archive twice, with different contents")
        if key not in seen:  # a copy listed again (the Reference FMUs have some) is unpacked once
            seen[key] = what
            named.append((info, name))
    end = -1
    for info in sorted(infos, key=lambda i: i.header_offset):
        if info.header_offset < end:
            raise ArchiveRefused(f"entry {info.filename!r} overlaps another entry's data")
        end = info.header_offset + LOCAL_HEADER.size + info.compress_size  # at least: names and extras follow
    return named


# ---- inflating ------------------------------------------------------------------------------------
class Budget:
    """The inflated bytes of one archive so far, against its limits."""

    def __init__(self, limits: Limits, archive_bytes: int):
        self.limits, self.archive_bytes, self.total = limits, archive_bytes, 0

    def add(self, name: str, inflated: int, entry_out: int, entry_in: int) -> None:
        """`inflated` more bytes; the entry is at `entry_out` bytes from `entry_in` compressed ones."""
        self.total += inflated
        limits = self.limits
        if entry_out > limits.ratio * entry_in + limits.slack:
            raise ArchiveRefused(f"entry {name!r} inflates more than {limits.ratio} times its compressed size "
                                 "(a zip bomb?)")
        if self.total > limits.total_bytes:
            raise ArchiveRefused(f"unpacks to more than {_size(limits.total_bytes)}")
        if self.total > limits.ratio * self.archive_bytes + limits.slack:
            raise ArchiveRefused(f"inflates more than {limits.ratio} times its {_size(self.archive_bytes)} "
                                 "(a zip bomb?)")


def _data_start(raw: BinaryIO, info: zipfile.ZipInfo) -> int:
    raw.seek(info.header_offset)
    header = raw.read(LOCAL_HEADER.size)
    if len(header) != LOCAL_HEADER.size or header[:4] != b"PK\x03\x04":
        raise ArchiveRefused(f"entry {info.filename!r}: no local header where the directory says")
    fields = LOCAL_HEADER.unpack(header)
    return info.header_offset + LOCAL_HEADER.size + fields[-2] + fields[-1]


def _chunks(raw: BinaryIO, info: zipfile.ZipInfo) -> Iterator[tuple[bytes, int]]:
    """The entry's inflated bytes, chunk by chunk, each with the compressed bytes consumed so far."""
    if info.compress_type not in METHODS:
        raise ArchiveRefused(f"entry {info.filename!r} uses compression method {info.compress_type}; "
                             "FMI and SSP archives use stored or deflate only")
    raw.seek(_data_start(raw, info))
    left, consumed = info.compress_size, 0
    inflater = zlib.decompressobj(-15) if info.compress_type == zipfile.ZIP_DEFLATED else None
    pending = b""
    while inflater is None or not inflater.eof:
        if not pending:
            pending = raw.read(min(CHUNK_IN if inflater is not None else CHUNK_OUT, left))
            left -= len(pending)
            if not pending:
                if inflater is None:
                    return
                raise ArchiveRefused(f"entry {info.filename!r}: the compressed data ends early")
        if inflater is None:
            consumed += len(pending)
            yield pending, consumed
            pending = b""
            continue
        block = inflater.decompress(pending, CHUNK_OUT)
        consumed += len(pending) - len(inflater.unconsumed_tail) - len(inflater.unused_data)
        pending = inflater.unconsumed_tail
        yield block, consumed


def inflate(raw: BinaryIO, info: zipfile.ZipInfo, name: str, budget: Budget,
            sink: Callable[[bytes], object]) -> None:
    """Stream one entry's inflated bytes into `sink` within the budget; its CRC and size checked."""
    _unpackable(info, name)
    crc = size = 0
    try:
        for block, consumed in _chunks(raw, info):
            size += len(block)
            budget.add(name, len(block), size, consumed)
            crc = zlib.crc32(block, crc)
            sink(block)
    except zlib.error as exc:
        raise ArchiveRefused(f"entry {name!r}: broken deflate data ({exc})") from None
    if size != info.file_size:
        raise ArchiveRefused(f"entry {name!r} declares {info.file_size} bytes but inflates to {size}")
    if crc != info.CRC:
        raise ArchiveRefused(f"entry {name!r}: CRC mismatch")


@contextlib.contextmanager
def _reading(path: str | Path, limits: Limits, origin_bytes: int | None) -> Iterator[tuple]:
    """(raw file, budget, checked entries) of an archive, closed afterwards."""
    path = Path(path)
    with open(path, "rb") as raw, zipfile.ZipFile(raw) as zf:
        budget = Budget(limits, path.stat().st_size if origin_bytes is None else origin_bytes)
        yield raw, budget, checked_entries(zf, limits)


# ---- what callers use ---------------------------------------------------------------------------
def extract_archive(path: str | Path, dest: str | Path, limits: Limits,
                    include: Callable[[str], bool] | None = None, origin_bytes: int | None = None) -> dict[str, int]:
    """Unpack the archive into the folder `dest` (which exists) within `limits`: the entries
    whose (unpacked) name `include` accepts, all without it. {name unpacked: its compressed size}
    of the files. On ArchiveRefused (or another error) what was unpacked stays: the caller removes
    `dest`."""
    dest, done = Path(dest), {}
    with _reading(path, limits, origin_bytes) as (raw, budget, entries):
        for info, name in entries:
            if include is not None and not include(name):
                continue
            target = dest.joinpath(*PurePosixPath(name).parts)
            if name.endswith("/"):
                target.mkdir(parents=True, exist_ok=True)
                continue
            target.parent.mkdir(parents=True, exist_ok=True)
            with open(target, "xb") as out:
                inflate(raw, info, name, budget, out.write)
            done[name] = info.compress_size
    return done


def extract_fmu(path: str | Path, dest: str | Path, include: Callable[[str], bool] | None = None) -> None:
    """Unpack an FMU into `dest` within FMU_LIMITS (for an FMU unpacked from an SSP, against the
    size it had in the SSP): the entries `include` accepts (by their name with forward slashes)."""
    extract_archive(path, dest, FMU_LIMITS, include, nested_origin(path))


def scan_archive(path: str | Path, limits: Limits, origin_bytes: int | None = None) -> None:
    """Inflate every entry to nowhere, as extract_archive would unpack it: ArchiveRefused if it
    breaks a limit (for the FMUs inside an SSP, checked when the SSP is read)."""
    with _reading(path, limits, origin_bytes) as (raw, budget, entries):
        for info, name in entries:
            if not name.endswith("/"):
                inflate(raw, info, name, budget, lambda block: None)


def read_entry(path: str | Path, name: str, max_bytes: int, limits: Limits = FMU_LIMITS) -> bytes:
    """One entry's bytes (KeyError if there is none), refused beyond `max_bytes` inflated."""
    with _reading(path, limits, None) as (raw, budget, entries):
        info = next((i for i, n in entries if n == name), None)
        if info is None:
            raise KeyError(name)
        parts: list[bytes] = []
        held = [0]

        def keep(block: bytes) -> None:
            held[0] += len(block)
            if held[0] > max_bytes:
                raise ArchiveRefused(f"entry {name!r} inflates to more than {_size(max_bytes)}")
            parts.append(block)

        inflate(raw, info, name, budget, keep)
    return b"".join(parts)


def read_entries(path: str | Path, limits: Limits = FMU_LIMITS) -> dict[str, bytes]:
    """Every file entry's bytes, by name, within `limits` (for archives read whole into memory)."""
    found: dict[str, bytes] = {}
    with _reading(path, limits, None) as (raw, budget, entries):
        for info, name in entries:
            if not name.endswith("/"):
                parts: list[bytes] = []
                inflate(raw, info, name, budget, parts.append)
                found[name] = b"".join(parts)
    return found


# ---- FMUs unpacked from SSP archives --------------------------------------------------------------
_NESTED: dict[Path, int] = {}  # an FMU file unpacked from an SSP: the compressed size it had there


def register_nested(path: Path, origin_bytes: int) -> None:
    """`path` was unpacked from an archive where it took `origin_bytes`: its own unpacking is held
    to the limits' ratio against those bytes, not against its inflated size."""
    _NESTED[Path(path).resolve()] = max(origin_bytes, 1)


def nested_origin(path: str | Path) -> int | None:
    return _NESTED.get(Path(path).resolve())
