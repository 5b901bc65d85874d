"""Every archive the orchestrator unpacks is held to limits on the bytes actually inflated: a nested
zip bomb (an SSP of a few KB holding an FMU holding 1 GiB of zeros) is refused with one line while
the temporary folder never holds 10 MB, whether the SSP compresses its FMU (refused unpacking the
SSP) or stores it (refused checking the FMU inside, when the SSP is read), and an FMU bomb run
alone is refused when its instance unpacks it. An FMU whose entries use backslashes runs, as
check_archive reads it; one whose backslashed name climbs out is refused in one line. The command
runs in a child process with TMPDIR an empty folder of its own, whose size is polled throughout."""

from __future__ import annotations

import os
import subprocess
import sys
import threading
import time
import zipfile
from pathlib import Path

import pytest

from tests.unit.orchestrator.fmi.test_unpack import bomb_fmu, raw_entry, raw_zip, zeros_stream

MB = 10**6
MiB = 2**20
CRASH = ("Traceback", "Segmentation", "core dumped")


def folder_bytes(folder: Path) -> int:
    total = 0
    for root, _, names in os.walk(folder):
        for name in names:
            try:
                total += os.lstat(os.path.join(root, name)).st_size
            except OSError:
                pass  # removed while we looked
    return total


def watched(tmp_path: Path, *args: str) -> tuple[subprocess.CompletedProcess, int]:
    """Run `orchestrator *args` with its own TMPDIR; (the outcome, the most that TMPDIR held)."""
    scratch = tmp_path / "TMPDIR"
    scratch.mkdir()
    peak, done = [0], threading.Event()

    def poll() -> None:
        while not done.is_set():
            peak[0] = max(peak[0], folder_bytes(scratch))
            time.sleep(0.0005)

    watcher = threading.Thread(target=poll, daemon=True)
    watcher.start()
    try:
        outcome = subprocess.run([sys.executable, "-m", "orchestrator.cli", *args], cwd=tmp_path, capture_output=True,
                                 text=True, timeout=120, env={**os.environ, "TMPDIR": str(scratch)})
    finally:
        done.set()
        watcher.join()
    return outcome, max(peak[0], folder_bytes(scratch))


def errors(outcome: subprocess.CompletedProcess) -> list[str]:
    assert not any(text in outcome.stderr for text in CRASH), outcome.stderr
    return [line for line in outcome.stderr.splitlines() if line.startswith("error:")]


@pytest.fixture(scope="module")
def ssp_entries(c_fmus, tmp_path_factory) -> dict[str, bytes]:
    """The entries of an SSP exported from a scenario of one Feedthrough."""
    folder = tmp_path_factory.mktemp("ssp")
    (folder / "s.toml").write_text(f'[components.f]\nfmu = "{c_fmus["Feedthrough"]}"\nparameters = {{ u = 1.0 }}\n'
                                   "[experiment]\nstop = 1.0\nstep = 0.1\n")
    done = subprocess.run([sys.executable, "-m", "orchestrator.cli", "export", "s.toml", "--ssp", "s.ssp"],
                          cwd=folder, capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    with zipfile.ZipFile(folder / "s.ssp") as zf:
        return {name: zf.read(name) for name in zf.namelist()}


def bombed_ssp(tmp_path: Path, entries: dict[str, bytes], method: int, mib: int = 1024) -> Path:
    """The SSP with its FMU replaced by a bomb of `mib` MiB, the FMU compressed (or stored) by `method`."""
    fmu = next(name for name in entries if name.endswith(".fmu"))
    bomb = bomb_fmu(tmp_path / "bomb.fmu", mib).read_bytes()
    path = tmp_path / "bomb.ssp"
    with zipfile.ZipFile(path, "w") as zf:
        for name, data in entries.items():
            zf.writestr(name, bomb if name == fmu else data, compress_type=method, compresslevel=9)
    return path


# 1 GiB: the FMU (1 MB) passes the SSP's own limits and is refused as the FMU it is; 3 GiB: the FMU
# (3 MB) inflates more than 200 times its bytes in the SSP and is refused unpacking the SSP
@pytest.mark.parametrize("mib, refused", [
    (1024, "resources/Feedthrough.fmu: entry 'resources/bomb.bin' inflates more than 200 times"),
    (3072, "entry 'resources/Feedthrough.fmu' inflates more than 200 times")])
def test_a_nested_zip_bomb_of_a_few_kb_is_refused_in_one_line_within_10_mb(ssp_entries, tmp_path, mib, refused):
    ssp = bombed_ssp(tmp_path, ssp_entries, zipfile.ZIP_DEFLATED, mib)
    assert ssp.stat().st_size < 12_000  # 1 or 3 GiB of zeros, twice deflated
    outcome, peak = watched(tmp_path, "run", str(ssp), "--out", "out")
    assert outcome.returncode == 2, outcome.stderr
    assert errors(outcome) == [f"error: {ssp}: {refused} its compressed size (a zip bomb?)"]
    assert peak < 10 * MB, f"the temporary folder held {peak / MB:.1f} MB"
    print(f"peak of the temporary folder: {peak / MB:.2f} MB")
    assert not any((tmp_path / "TMPDIR").iterdir()) and not (tmp_path / "out" / "result.csv").exists()


def test_an_ssp_storing_an_fmu_bomb_is_refused_when_it_is_read(ssp_entries, tmp_path):
    ssp = bombed_ssp(tmp_path, ssp_entries, zipfile.ZIP_STORED)
    for command in ("validate", "run"):
        outcome, peak = watched(tmp_path, command, str(ssp), *(("--out", "out") if command == "run" else ()))
        assert outcome.returncode == 2, outcome.stderr
        assert errors(outcome) == [f"error: {ssp}: resources/Feedthrough.fmu: entry 'resources/bomb.bin' inflates "
                                   "more than 200 times its compressed size (a zip bomb?)"]
        assert peak < 10 * MB, f"{command}: the temporary folder held {peak / MB:.1f} MB"
        print(f"{command}: peak of the temporary folder: {peak / MB:.2f} MB")
        (tmp_path / "TMPDIR").rmdir()


def test_an_fmu_bomb_run_alone_is_refused_when_its_instance_unpacks_it(c_fmus, tmp_path):
    bomb = tmp_path / "bomb.fmu"
    stream, crc = zeros_stream(1024)
    with zipfile.ZipFile(c_fmus["Feedthrough"]) as zf:
        entries = [raw_entry(info.filename, zf.read(info)) for info in zf.infolist()]
    raw_zip(bomb, [*entries, raw_entry("resources/bomb.bin", stream, size=1024 * MiB, crc=crc)])
    outcome, peak = watched(tmp_path, "run", str(bomb), "--out", "out")
    assert outcome.returncode != 0
    lines = errors(outcome)
    assert len(lines) == 1 and f"{bomb}: entry 'resources/bomb.bin' inflates more than 200 times" in lines[0], lines
    assert "extract" in lines[0]
    assert peak < 10 * MB, f"the temporary folder held {peak / MB:.1f} MB"
    print(f"peak of the temporary folder: {peak / MB:.2f} MB")


def test_an_fmu_with_backslashes_in_its_names_runs_and_one_climbing_out_is_refused(c_fmus, tmp_path):
    with zipfile.ZipFile(c_fmus["Feedthrough"]) as zf:
        entries = {info.filename.replace("/", "\\"): zf.read(info) for info in zf.infolist()}
    windows = tmp_path / "windows.fmu"
    raw_zip(windows, [raw_entry(name, data) for name, data in entries.items()])
    outcome, _ = watched(tmp_path, "run", str(windows), "--out", "out")
    assert outcome.returncode == 0 and errors(outcome) == [], outcome.stderr
    assert (tmp_path / "out" / "result.csv").is_file()
    climbing = tmp_path / "climbing.fmu"
    raw_zip(climbing, [*(raw_entry(name, data) for name, data in entries.items()),
                       raw_entry("resources\\..\\..\\evil.txt", b"x")])
    (tmp_path / "TMPDIR").rmdir()
    outcome, _ = watched(tmp_path, "run", str(climbing), "--out", "out2")
    assert outcome.returncode == 2
    lines = errors(outcome)
    assert len(lines) == 1 and "entry 'resources\\\\..\\\\..\\\\evil.txt' points outside the archive ('..')" in lines[0]
    assert not (tmp_path / "evil.txt").exists() and not (tmp_path.parent / "evil.txt").exists()
