"""fmi.unpack: archives unpacked within limits on the bytes actually inflated (entries, total size,
ratio, names), whatever their headers declare; the zips are written here byte by byte where
zipfile would not write them (a lying header, a bomb's deflate stream built without inflating it)."""

from __future__ import annotations

import struct
import zipfile
import zlib
from pathlib import Path

import pytest

from orchestrator.fmi.fmu_archive import ModelFileError, check_archive
from orchestrator.fmi.unpack import (
    FMU_LIMITS,
    ArchiveRefused,
    Limits,
    extract_archive,
    extract_fmu,
    nested_origin,
    read_entries,
    read_entry,
    register_nested,
    scan_archive,
)

MiB = 2**20
STORED, DEFLATED = zipfile.ZIP_STORED, zipfile.ZIP_DEFLATED


# ---- writing zips as an attacker would ------------------------------------------------------------
def zeros_stream(mib: int) -> tuple[bytes, int]:
    """(raw deflate stream of `mib` MiB of zeros, its CRC-32), in about mib KB, without deflating
    them all: after a full flush the compressor's state is the same, so one MiB's output repeats."""
    c = zlib.compressobj(9, zlib.DEFLATED, -15)
    first = c.compress(bytes(MiB)) + c.flush(zlib.Z_FULL_FLUSH)
    block = c.compress(bytes(MiB)) + c.flush(zlib.Z_FULL_FLUSH)
    stream = first + block * (mib - 1) + c.flush()
    crc, zeros = 0, bytes(MiB)
    for _ in range(mib):
        crc = zlib.crc32(zeros, crc)
    return stream, crc


def raw_entry(name: str, data: bytes, method: int = DEFLATED, size: int | None = None, crc: int | None = None,
              attr: int = 0o644 << 16, flags: int = 0) -> tuple:
    """An entry of raw_zip: `data` is stored as it is for STORED, deflated for DEFLATED unless
    `size` and `crc` say it is a stream already."""
    if size is None:
        size, crc = len(data), zlib.crc32(data)
        if method == DEFLATED:
            c = zlib.compressobj(9, zlib.DEFLATED, -15)
            data = c.compress(data) + c.flush()
    return name, method, data, crc, size, attr, flags


def raw_zip(path: Path, entries: list[tuple], offsets: list[int] | None = None) -> Path:
    """A zip of raw entries; `offsets` points central directory entries at other local headers."""
    out, central, starts = bytearray(), bytearray(), []
    for name, method, data, crc, size, _, flags in entries:
        n = name.encode()
        starts.append(len(out))
        out += struct.pack("<4s5H3L2H", b"PK\x03\x04", 20, flags, method, 0, 0x21, crc, len(data), size, len(n), 0)
        out += n + data
    for i, (name, method, data, crc, size, attr, flags) in enumerate(entries):
        n = name.encode()
        offset = starts[i] if offsets is None else offsets[i]
        central += struct.pack("<4s6H3L5H2L", b"PK\x01\x02", 0x0314, 20, flags, method, 0, 0x21, crc, len(data), size,
                               len(n), 0, 0, 0, 0, attr, offset) + n
    eocd = struct.pack("<4s4H2LH", b"PK\x05\x06", 0, 0, len(entries), len(entries), len(central), len(out), 0)
    path.write_bytes(bytes(out + central + eocd))
    return path


def bomb_fmu(path: Path, mib: int = 1024) -> Path:
    """A small FMU-shaped archive with `mib` MiB of zeros in resources/bomb.bin."""
    stream, crc = zeros_stream(mib)
    return raw_zip(path, [raw_entry("modelDescription.xml", b"<fmiModelDescription/>"),
                          raw_entry("resources/bomb.bin", stream, size=mib * MiB, crc=crc)])


def files(folder: Path) -> dict[str, bytes]:
    return {p.relative_to(folder).as_posix(): p.read_bytes() for p in folder.rglob("*") if p.is_file()}


# ---- unpacking what is fine -------------------------------------------------------------------------
def test_an_ordinary_archive_unpacks_as_zipfile_reads_it(tmp_path):
    archive = tmp_path / "a.fmu"
    with zipfile.ZipFile(archive, "w") as zf:
        zf.writestr("modelDescription.xml", "<x/>" * 1000, compress_type=DEFLATED)
        zf.writestr("binaries/linux64/m.so", bytes(range(256)) * 500, compress_type=STORED)
        zf.writestr("resources/", b"")
        zf.writestr("resources/empty.txt", b"", compress_type=DEFLATED)
        zf.writestr("documentation/index.html", "doc", compress_type=DEFLATED)
    dest = tmp_path / "out"
    dest.mkdir()
    extract_fmu(archive, dest, include=lambda name: not name.startswith("documentation/"))
    with zipfile.ZipFile(archive) as zf:
        expected = {n: zf.read(n) for n in zf.namelist() if not n.endswith("/") and not n.startswith("doc")}
    assert files(dest) == expected and (dest / "resources").is_dir()
    assert read_entries(archive) == {**expected, "documentation/index.html": b"doc"}
    assert read_entry(archive, "modelDescription.xml", 4000) == b"<x/>" * 1000


def test_backslashes_are_separators_in_fmus_as_check_archive_reads_them(tmp_path):
    archive = raw_zip(tmp_path / "w.fmu", [raw_entry("modelDescription.xml", b"<x/>"),
                                           raw_entry("binaries\\linux64\\m.so", b"\x7fELF")])
    dest = tmp_path / "out"
    dest.mkdir()
    extract_fmu(archive, dest)
    assert files(dest) == {"modelDescription.xml": b"<x/>", "binaries/linux64/m.so": b"\x7fELF"}
    assert check_archive(archive) == ("linux64/m.so",)
    with pytest.raises(ArchiveRefused, match="points outside"):  # SSPs (backslashes=False) refuse them
        scan_archive(archive, Limits(entries=10, total_bytes=MiB, ratio=200))


# ---- names ------------------------------------------------------------------------------------------
@pytest.mark.parametrize("name", ["/etc/passwd", "../up.txt", "resources/../../up.txt", "C:/x.txt",
                                  "resources\\..\\..\\up.txt"])
def test_names_that_leave_the_folder_are_refused_by_unpacking_and_check_archive(tmp_path, name):
    archive = raw_zip(tmp_path / "n.fmu", [raw_entry("modelDescription.xml", b"<x/>"), raw_entry(name, b"x")])
    dest = tmp_path / "out"
    dest.mkdir()
    with pytest.raises(ArchiveRefused, match="points outside the archive"):
        extract_fmu(archive, dest)
    assert files(dest) == {} and not (tmp_path / "up.txt").exists()
    with pytest.raises(ModelFileError, match="^refused: entry .* points outside the archive"):
        check_archive(archive)


@pytest.mark.parametrize("entry, reason", [
    (raw_entry("resources/link", b"/etc/passwd", attr=0o120777 << 16), "'resources/link' is a symbolic link"),
    (raw_entry("resources/secret", b"x", flags=0x1), "'resources/secret' is encrypted"),
])
def test_links_and_encrypted_entries_are_refused_where_they_are_unpacked(tmp_path, entry, reason):
    archive = raw_zip(tmp_path / "l.fmu", [raw_entry("modelDescription.xml", b"<x/>"), entry])
    with pytest.raises(ArchiveRefused, match=reason):
        scan_archive(archive, FMU_LIMITS)
    dest = tmp_path / "out"
    dest.mkdir()
    extract_fmu(archive, dest, include=lambda name: name == "modelDescription.xml")  # left packed: fine
    assert check_archive(archive) == ()


def test_a_name_listed_twice_with_other_contents_is_refused(tmp_path):
    archive = raw_zip(tmp_path / "l.fmu", [raw_entry("modelDescription.xml", b"<x/>"),
                                           raw_entry("modelDescription.xml", b"<y/>")])
    with pytest.raises(ArchiveRefused, match="'modelDescription.xml' is in the archive twice, with different"):
        scan_archive(archive, FMU_LIMITS)
    with pytest.raises(ModelFileError, match="is in the archive twice"):
        check_archive(archive)


def test_a_name_twice_after_backslashes_become_slashes_is_refused_unless_it_is_a_copy(tmp_path):
    archive = raw_zip(tmp_path / "d.fmu", [raw_entry("resources/a", b"1"), raw_entry("resources\\a", b"2")])
    with pytest.raises(ArchiveRefused, match="'resources/a' is in the archive twice, with different contents"):
        scan_archive(archive, FMU_LIMITS)
    copies = raw_zip(tmp_path / "c.fmu", [raw_entry("resources/", b""), raw_entry("resources/a", b"1"),
                                          raw_entry("resources/", b""), raw_entry("resources/a", b"1")])
    dest = tmp_path / "out"
    dest.mkdir()
    extract_fmu(copies, dest)  # as the Reference FMUs 3.0 list their extra/ files twice
    assert files(dest) == {"resources/a": b"1"}


# ---- sizes, counted as they inflate ----------------------------------------------------------------
def test_a_zip_bomb_is_stopped_after_about_a_mebibyte_whatever_it_declares(tmp_path):
    archive = bomb_fmu(tmp_path / "bomb.fmu", mib=1024)
    assert archive.stat().st_size < 1.1 * MiB
    dest = tmp_path / "out"
    dest.mkdir()
    with pytest.raises(ArchiveRefused, match=r"^entry 'resources/bomb.bin' inflates more than 200 times its "
                                             r"compressed size \(a zip bomb\?\)$"):
        extract_fmu(archive, dest)
    assert (dest / "resources" / "bomb.bin").stat().st_size < 2 * MiB  # the inflated bytes written


def test_a_header_that_understates_the_size_changes_nothing(tmp_path):
    stream, crc = zeros_stream(64)
    archive = raw_zip(tmp_path / "liar.fmu", [raw_entry("resources/small.bin", stream, size=100, crc=crc)])
    with pytest.raises(ArchiveRefused, match="inflates more than 200 times"):
        scan_archive(archive, FMU_LIMITS)
    with pytest.raises(ArchiveRefused, match="declares 100 bytes but inflates to 67108864"):
        scan_archive(archive, Limits(entries=10, total_bytes=2**30, ratio=10**6))


def test_the_total_the_entry_count_and_the_whole_archives_ratio_are_limits(tmp_path):
    data = bytes(range(256)) * 4096  # 1 MiB that does not deflate
    archive = raw_zip(tmp_path / "t.zip", [raw_entry(f"f{i}", data, method=STORED) for i in range(3)])
    with pytest.raises(ArchiveRefused, match="^unpacks to more than 2 MiB$"):
        scan_archive(archive, Limits(entries=10, total_bytes=2 * MiB, ratio=200))
    with pytest.raises(ArchiveRefused, match="^3 entries, more than the 2 allowed$"):
        scan_archive(archive, Limits(entries=2, total_bytes=2**30, ratio=200))
    scan_archive(archive, Limits(entries=3, total_bytes=3 * MiB, ratio=1, slack=0))
    # the archive held to the bytes it took elsewhere (an FMU inside an SSP): 3 MiB from 1 KiB
    with pytest.raises(ArchiveRefused, match=r"^inflates more than 200 times its 0.0009765\d* MiB \(a zip bomb\?\)$"):
        scan_archive(archive, Limits(entries=10, total_bytes=2**30, ratio=200), origin_bytes=1024)


def test_an_fmu_unpacked_from_an_ssp_is_held_to_the_bytes_it_took_there(tmp_path):
    data = bytes(range(256)) * 4096 * 3  # 3 MiB that does not deflate: fine for a 3 MiB FMU
    archive = raw_zip(tmp_path / "inner.fmu", [raw_entry("resources/data.bin", data, method=STORED)])
    dest = tmp_path / "first"
    dest.mkdir()
    extract_fmu(archive, dest)
    register_nested(archive, 1024)  # ... but not for one that took 1 KiB in its SSP
    assert nested_origin(archive) == 1024
    dest = tmp_path / "second"
    dest.mkdir()
    with pytest.raises(ArchiveRefused, match="inflates more than 200 times its"):
        extract_fmu(archive, dest)


# ---- damage ----------------------------------------------------------------------------------------
def test_damaged_entries_are_refused_in_one_line(tmp_path):
    good = raw_entry("resources/a.txt", b"hello world" * 100)
    name, method, data, crc, size, attr, flags = good
    cases = {
        "crc": ([(name, method, data, crc ^ 1, size, attr, flags)], "CRC mismatch"),
        "truncated": ([(name, method, data[:-5], crc, size, attr, flags)], "ends early|inflates to|broken"),
        "garbage": ([(name, method, b"\xff" * len(data), crc, size, attr, flags)], "broken deflate data"),
        "bzip2": ([(name, zipfile.ZIP_BZIP2, data, crc, size, attr, flags)], "compression method 12"),
    }
    for case, (entries, reason) in cases.items():
        archive = raw_zip(tmp_path / f"{case}.zip", entries)
        with pytest.raises(ArchiveRefused, match=reason) as refused:
            scan_archive(archive, FMU_LIMITS)
        assert "\n" not in str(refused.value), case


def test_entries_sharing_their_data_are_refused(tmp_path):
    stream, crc = zeros_stream(1)
    entries = [raw_entry(f"r/{i}", stream, size=MiB, crc=crc) for i in range(3)]
    archive = raw_zip(tmp_path / "overlap.zip", entries, offsets=[0, 0, 0])
    with pytest.raises(ArchiveRefused, match="overlaps another entry's data"):
        scan_archive(archive, FMU_LIMITS)


def test_read_entry_is_bounded_and_says_what_is_missing(tmp_path):
    archive = raw_zip(tmp_path / "r.fmu", [raw_entry("modelDescription.xml", b"x" * 5000)])
    with pytest.raises(ArchiveRefused, match="'modelDescription.xml' inflates to more than"):
        read_entry(archive, "modelDescription.xml", 4096)
    with pytest.raises(KeyError):
        read_entry(archive, "resources/none", 4096)


def test_extract_archive_reports_the_compressed_size_of_each_file(tmp_path):
    archive = raw_zip(tmp_path / "s.zip", [raw_entry("a/", b"", method=STORED), raw_entry("a/b", b"z" * 1000)])
    dest = tmp_path / "out"
    dest.mkdir()
    done = extract_archive(archive, dest, FMU_LIMITS)
    assert list(done) == ["a/b"] and 0 < done["a/b"] < 100
