"""`validate` checks what `run` will need of each FMU: FMI 2.0 or 3.0, a Co-Simulation interface, and the
library of its modelIdentifier for this machine's platform. An FMU that lacks one is refused by
both commands in one line (exit 2) that names what it has, before any binary is loaded."""

from __future__ import annotations

import dataclasses

import fmpy
import pytest

from orchestrator import cli
from orchestrator.fmi.model_description import binary_problem, read_model_info
from tests.fixtures.fmu_variants import fmu_variant, on_platform

HERE = fmpy.platform  # linux64 where the C fixtures build


def variants(counter, tmp_path) -> dict:
    """name: (the FMU, what is wrong with it)."""
    version = lambda v: lambda text: text.replace('fmiVersion="2.0"', f'fmiVersion="{v}"')  # noqa: E731
    return {
        "Windows": (fmu_variant(counter, tmp_path / "Windows.fmu", member=on_platform("win64")),
                    f"has binaries for win64 only; this machine needs {HERE}"),
        "Renamed": (fmu_variant(counter, tmp_path / "Renamed.fmu",
                                member=lambda name: name.replace("/Counter.so", "/counter_v2.so")),
                    f"no binaries/{HERE}/Counter.so (the library of modelIdentifier Counter); it has "
                    f"binaries/{HERE}/counter_v2.so"),
        "SourceOnly": (fmu_variant(counter, tmp_path / "SourceOnly.fmu",
                                   member=lambda name: None if name.startswith("binaries/") else name),
                       f"no binaries for any platform; this machine needs {HERE}"),
        # an FMI 2.0 description that declares 3.0: read as FMI 3.0, it is named by the schema
        "Fmi3": (fmu_variant(counter, tmp_path / "Fmi3.fmu", xml=version("3.0")),
                 "modelDescription.xml is not the FMI 3.0 it declares (line 5: Element 'fmiModelDescription', "
                 "attribute 'guid': The attribute 'guid' is not allowed.)"),
        "Fmi1": (fmu_variant(counter, tmp_path / "Fmi1.fmu", xml=version("1.0")),
                 "FMI version 1.0 is not supported (only 2.0 and 3.0)"),
        # an FMU with neither interface (a Model Exchange one runs as such: tests/system/test_model_exchange*)
        "NoInterface": (fmu_variant(counter, tmp_path / "NoInterface.fmu",
                                    xml=lambda text: text.replace("<CoSimulation ", "<Other ")),
                        "neither Co-Simulation nor Model Exchange (no <CoSimulation> or <ModelExchange> element)"),
    }


@pytest.mark.parametrize("name", ["Windows", "Renamed", "SourceOnly", "Fmi3", "Fmi1", "NoInterface"])
def test_validate_and_run_refuse_what_run_could_not_load_in_one_line(c_fmus, tmp_path, capsys, name):
    fmu, why = variants(c_fmus["Counter"], tmp_path)[name]
    for command in ("validate", "run"):
        code = cli.main([command, str(fmu), *(["--out", str(tmp_path / "out")] if command == "run" else [])])
        assert code == 2, command
        assert capsys.readouterr().err == f"error: {fmu}: components.{name}.fmu: {fmu}: {why}\n", command
    assert not (tmp_path / "out").exists()  # refused before anything was written


def test_in_a_scenario_the_line_names_the_component(c_fmus, tmp_path, capsys):
    fmu, why = variants(c_fmus["Counter"], tmp_path)["Windows"]
    path = tmp_path / "s.toml"
    path.write_text(f'[components.ok]\nfmu = "{c_fmus["Counter"]}"\n[components.win]\nfmu = "{fmu}"\n'
                    "[experiment]\nstop = 1.0\nstep = 0.1\n")
    assert cli.main(["validate", str(path)]) == 2
    assert capsys.readouterr().err == f"error: {path}:4: components.win.fmu: {fmu}: {why}\n"


def test_every_platform_the_fmu_has_is_named(c_fmus):
    model = read_model_info(c_fmus["Counter"])
    assert binary_problem(model) is None
    others = dataclasses.replace(model, binaries=("win64/Counter.dll", "darwin64/Counter.dylib", "win32/Counter.dll",
                                                  "win64/helper.dll"))
    assert binary_problem(others) == f"has binaries for darwin64, win32, win64 only; this machine needs {HERE}"
