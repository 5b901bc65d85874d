"""A fresh clone has no fmus/: commands build what a scenario or sweep file names, once."""

import shutil
from pathlib import Path

from orchestrator.prebuild import build_fmus_named_by

ROOT = Path(__file__).resolve().parents[1]


def test_files_build_the_fmus_they_name_and_only_once(tmp_path):
    for folder in ("blocks", "scenarios"):
        shutil.copytree(ROOT / folder, tmp_path / folder, ignore=shutil.ignore_patterns("__pycache__"))
    sweep = tmp_path / "scenarios" / "fig5_frequency_sweep.toml"  # names fig2_sine_2hz.toml: Sine, Swimmer
    loop = tmp_path / "scenarios" / "rio_negative_lag.toml"  # Rio, Swimmer, FirstOrder
    built = build_fmus_named_by(sweep)
    assert sorted(p.name for p in built) == ["Sine.fmu", "Swimmer.fmu"]
    assert sorted(p.name for p in build_fmus_named_by(sweep, loop)) == ["FirstOrder.fmu", "Rio.fmu"]
    assert build_fmus_named_by(sweep, loop) == []  # up to date
    assert sorted(p.name for p in (tmp_path / "fmus").glob("*.fmu")) == [
        "FirstOrder.fmu", "Rio.fmu", "Sine.fmu", "Swimmer.fmu"]
