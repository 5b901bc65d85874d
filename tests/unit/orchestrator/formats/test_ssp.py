"""SSP export and import: a schema-valid archive, a lossless round trip, the same run, clean
failures. Expected values come from the scenario files themselves (read with tomllib, not with
the loader under test) and from the FMUs' own model descriptions."""

from __future__ import annotations

import math
import re
import shutil
import tomllib
import zipfile
from pathlib import Path

import numpy as np
import pytest
from fmpy import read_model_description
from fmpy.ssp.ssd import read_ssd
from lxml import etree

from orchestrator.cli import main
from orchestrator.errors import ScenarioError, UserError
from orchestrator.formats.ssp_names import NS
from orchestrator.formats.ssp_write import write_ssp
from orchestrator.loading import load_scenario
from orchestrator.master import run
from orchestrator.results import read_csv
from orchestrator.validate.scenario import _Validator as Validator
from tests.fixtures.paths import SCENARIOS

# Every kind of value a scenario can hold: Real and Boolean parameters, a start time, Jacobi, and a
# record list with an interval. A 2 s run, so comparing whole runs stays fast.
EVERY_KIND = """\
description = "round trip: every kind of value"
connections = ["source.y -> plant.u"]

[components.source]
fmu = "{fmus}/Sine.fmu"
parameters = {{ amplitude = 2.5e-5, f = 3.0, phase = 0.1 }}

[components.plant]
fmu = "{fmus}/Swimmer.fmu"
parameters = {{ water = false, m1 = 6e-4 }}

[experiment]
start = 0.5
stop = 2.5
step = 2e-3
algorithm = "jacobi"

[record]
variables = ["plant.vx", "plant.phi1"]
interval = 4e-3
"""


@pytest.fixture(scope="module")
def every_kind(built_fmus, tmp_path_factory) -> Path:
    path = tmp_path_factory.mktemp("scenario") / "every_kind.toml"
    path.write_text(EVERY_KIND.format(fmus=built_fmus["Sine"].parent.as_posix()))
    return path


@pytest.fixture(scope="module", params=["fig2_sine_2hz.toml", "rio_negative_lag.toml", "every_kind"])
def scenario_file(request, every_kind) -> Path:
    return every_kind if request.param == "every_kind" else SCENARIOS / request.param


def ssd_root(archive: Path) -> etree._Element:
    with zipfile.ZipFile(archive) as zf:
        return etree.fromstring(zf.read("SystemStructure.ssd"))


def assert_same_scenario(back, original) -> None:
    assert list(back.components) == list(original.components)
    for name, component in original.components.items():
        copy = back.components[name]
        assert copy.fmu.read_bytes() == component.fmu.read_bytes(), name
        assert copy.parameters == component.parameters, name
        assert [type(v) for v in copy.parameters.values()] == [type(v) for v in component.parameters.values()]
    assert back.connections == original.connections
    assert back.experiment == original.experiment
    assert back.record == original.record
    assert back.record_interval == original.record_interval
    assert back.description == original.description


def test_archive_is_valid_ssp_with_fmus_bindings_and_experiment(scenario_file, tmp_path):
    scenario = load_scenario(scenario_file)
    written = tomllib.loads(scenario_file.read_text())
    archive = write_ssp(scenario, tmp_path / "system.ssp")

    ssd = read_ssd(str(archive), validate=True)  # fmpy checks it against the SSP 1.0 schema
    fmus = {name: Path(c["fmu"]).name for name, c in written["components"].items()}
    with zipfile.ZipFile(archive) as zf:
        assert sorted(zf.namelist()) == sorted({"SystemStructure.ssd", *(f"resources/{f}" for f in fmus.values())})
    assert {c.name: c.source for c in ssd.system.elements} == {n: f"resources/{f}" for n, f in fmus.items()}
    assert sorted((c.startElement, c.startConnector, c.endElement, c.endConnector) for c in ssd.system.connections) \
        == sorted(tuple(e.strip() for e in text.replace("->", ".").split(".")) for text in written["connections"])

    for component in ssd.system.elements:  # connectors: every port of the FMU, kind = causality
        md = read_model_description(str(scenario.components[component.name].fmu))
        expected = {v.name: v.causality for v in md.modelVariables if v.causality in ("parameter", "input", "output")}
        assert {c.name: c.kind for c in component.connectors} == expected
        bound = {p.name: p.value for b in component.parameterBindings for s in b.parameterValues for p in s.parameters}
        wanted = written["components"][component.name].get("parameters", {})
        assert bound.keys() == wanted.keys()
        for key, value in wanted.items():
            assert (bound[key] == ("true" if value else "false")) if isinstance(value, bool) \
                else float(bound[key]) == value

    experiment = ssd_root(archive).find("ssd:DefaultExperiment", NS)
    assert float(experiment.get("startTime")) == written["experiment"].get("start", 0.0)
    assert float(experiment.get("stopTime")) == written["experiment"]["stop"]
    osp_step = experiment.find("ssd:Annotations/ssc:Annotation/osp:Algorithm/osp:FixedStepAlgorithm", NS)
    assert float(osp_step.get("baseStepSize")) == written["experiment"]["step"]


def test_round_trip_through_archive_and_folder_is_lossless(scenario_file, tmp_path):
    original = load_scenario(scenario_file)
    (tmp_path / "a").mkdir()
    archive = write_ssp(original, tmp_path / "a" / "system.ssp")
    back = load_scenario(archive)  # load_scenario dispatches SSP paths to read_ssp
    assert_same_scenario(back, original)
    assert back.path == archive

    folder = tmp_path / "unpacked"
    with zipfile.ZipFile(archive) as zf:
        zf.extractall(folder)
    assert_same_scenario(load_scenario(folder), original)

    (tmp_path / "b").mkdir()  # a second generation writes the same system description
    again = write_ssp(back, tmp_path / "b" / "system.ssp")
    assert etree.tostring(ssd_root(again)) == etree.tostring(ssd_root(archive))


def test_overrides_apply_to_an_ssp_like_to_a_scenario_file(every_kind, tmp_path):
    archive = write_ssp(load_scenario(every_kind), tmp_path / "system.ssp")
    changed = load_scenario(archive, {"source.f": 2.0, "plant.water": True})
    assert changed.components["source"].parameters == {"amplitude": 2.5e-5, "f": 2.0, "phase": 0.1}
    assert changed.components["plant"].parameters == {"water": True, "m1": 6e-4}
    with pytest.raises(ScenarioError, match=r"source has no parameter or input 'ff' \(did you mean source.f\?\)"):
        load_scenario(archive, {"source.ff": 2.0})


def test_ssp_runs_exactly_like_its_scenario(every_kind, tmp_path):
    scenario = load_scenario(every_kind)
    expected = run(scenario)
    archive = write_ssp(scenario, tmp_path / "system.ssp")
    got = run(load_scenario(archive))
    assert expected.stopped is None and got.stopped is None
    assert got.columns == expected.columns == ["time", "plant.vx", "plant.phi1"]
    assert len(got) == round((2.5 - 0.5) / 4e-3) + 1
    assert np.array_equal(got.time, expected.time)
    for column in expected.columns[1:]:
        assert np.array_equal(got[column], expected[column]), column
    assert np.ptp(got["plant.phi1"]) > 0.1  # the plant really moved: not a comparison of zeros


def test_run_command_runs_an_ssp_like_its_scenario_file(every_kind, tmp_path):
    archive = tmp_path / "system.ssp"
    assert main(["export", str(every_kind), "--ssp", str(archive)]) == 0
    assert main(["run", str(every_kind), "--out", str(tmp_path / "from_toml")]) == 0
    assert main(["run", str(archive), "--out", str(tmp_path / "from_ssp")]) == 0
    from_toml, from_ssp = (read_csv(tmp_path / d / "result.csv") for d in ("from_toml", "from_ssp"))
    assert from_ssp.columns == from_toml.columns
    assert np.array_equal(from_ssp.data, from_toml.data)


def test_export_command_writes_the_archive(every_kind, tmp_path, capsys):
    target = tmp_path / "out.ssp"
    assert main(["export", str(every_kind), "--ssp", str(target), "--set", "source.f=2.5"]) == 0
    assert "wrote" in capsys.readouterr().out
    assert load_scenario(target).components["source"].parameters["f"] == 2.5
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out.ssp"]  # no temporary file left
    # another step (e.g. shorter, for a tool that holds its inputs): in libcosim's element and ours
    step = load_scenario(every_kind).experiment.step / 2
    assert main(["export", str(every_kind), "--ssp", str(tmp_path / "half.ssp"), "--step", repr(step)]) == 0
    assert load_scenario(tmp_path / "half.ssp").experiment.step == step
    with zipfile.ZipFile(tmp_path / "half.ssp") as archive:
        assert f'baseStepSize="{step!r}"' in archive.read("SystemStructure.ssd").decode()


MASTER_ONLY = {"extrapolation": 2, "tolerance": 1e-4, "min_step": 1e-5, "max_step": 0.01, "loop_tolerance": 1e-8,
               "max_iterations": 20}


def test_settings_only_this_master_honours_survive_the_round_trip_and_the_export_says_so(every_kind, tmp_path,
                                                                                         capsys):
    settings = "".join(f"{key} = {value!r}\n" for key, value in MASTER_ONLY.items())
    path = tmp_path / "controlled.toml"
    path.write_text(every_kind.read_text().replace('algorithm = "jacobi"\n', f'algorithm = "jacobi"\n{settings}'))
    original = load_scenario(path)
    assert {key: getattr(original.experiment, key) for key in MASTER_ONLY} == MASTER_ONLY
    archive = write_ssp(original, tmp_path / "controlled.ssp")
    assert_same_scenario(load_scenario(archive), original)

    assert main(["export", str(path), "--ssp", str(tmp_path / "again.ssp")]) == 0
    note = capsys.readouterr().out.splitlines()[-1]
    assert note.startswith("note: ") and all(f"{key} = " in note for key in MASTER_ONLY)
    assert main(["export", str(every_kind), "--ssp", str(tmp_path / "plain.ssp")]) == 0
    assert "note:" not in capsys.readouterr().out  # fixed steps, held inputs: nothing another tool would miss


def test_a_master_setting_in_the_annotation_that_is_not_an_integer_is_named(every_kind, tmp_path):
    path = tmp_path / "controlled.toml"
    text = every_kind.read_text()
    path.write_text(text.replace('algorithm = "jacobi"\n', 'algorithm = "jacobi"\nextrapolation = 1\n'))
    folder = tmp_path / "unpacked"
    with zipfile.ZipFile(write_ssp(load_scenario(path), tmp_path / "c.ssp")) as zf:
        zf.extractall(folder)
    ssd = folder / "SystemStructure.ssd"
    ssd.write_text(ssd.read_text().replace('extrapolation="1"', 'extrapolation="one"'))
    with pytest.raises(ScenarioError) as caught:
        load_scenario(folder)
    assert any("extrapolation = 'one' is not an integer" in p for p in caught.value.problems)


def one_error_line(capsys) -> str:
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1, err
    assert err[0].startswith("error: ")
    return err[0]


def test_invalid_scenario_fails_with_one_line_and_writes_nothing(every_kind, tmp_path, capsys):
    bad = tmp_path / "bad.toml"
    bad.write_text(every_kind.read_text().replace("phase = 0.1", "phasee = 0.1"))
    target = tmp_path / "out" / "bad.ssp"
    target.parent.mkdir()
    assert main(["export", str(bad), "--ssp", str(target)]) == 2
    line = one_error_line(capsys)
    assert "bad.toml:6: components.source.parameters.phasee" in line and "did you mean source.phase?" in line
    assert list(target.parent.iterdir()) == []


@pytest.mark.parametrize("where, message", [
    ("missing/out.ssp", r"cannot write the archive, folder .*missing does not exist"),
    ("a_folder", r"a_folder: is a directory, expected an archive file name"),
])
def test_unwritable_path_fails_with_one_line(every_kind, tmp_path, capsys, where, message):
    (tmp_path / "a_folder").mkdir()
    before = sorted(tmp_path.rglob("*"))
    assert main(["export", str(every_kind), "--ssp", str(tmp_path / where)]) == 2
    assert re.search(message, one_error_line(capsys))
    assert sorted(tmp_path.rglob("*")) == before


def test_failure_while_writing_leaves_the_old_archive_and_no_partial_one(every_kind, tmp_path, monkeypatch):
    scenario = load_scenario(every_kind)
    target = write_ssp(scenario, tmp_path / "system.ssp")
    old = target.read_bytes()

    def disk_full(*args, **kwargs):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(zipfile.ZipFile, "write", disk_full)
    with pytest.raises(UserError, match=r"system.ssp: cannot write the archive \(No space left on device\)"):
        write_ssp(scenario, target)
    assert target.read_bytes() == old
    assert [p.name for p in tmp_path.iterdir()] == ["system.ssp"]


# ---- SSPs written by other tools ------------------------------------------------------------------
FOREIGN_SSD = """\
<?xml version="1.0" encoding="UTF-8"?>
<ssd:SystemStructureDescription xmlns:ssd="http://ssp-standard.org/SSP1/SystemStructureDescription"
    xmlns:ssc="http://ssp-standard.org/SSP1/SystemStructureCommon"
    xmlns:ssv="http://ssp-standard.org/SSP1/SystemStructureParameterValues"
    xmlns:osp="http://opensimulationplatform.com/SSP/OSPAnnotations" name="from another tool" version="1.0">
  <ssd:System name="sine into lag">
    <ssd:ParameterBindings>
      <ssd:ParameterBinding>
        <ssd:ParameterValues>
          <ssv:ParameterSet version="1.0" name="system level">
            <ssv:Parameters>
              <ssv:Parameter name="filter.T"><ssv:Real value="0.25"/></ssv:Parameter>
              <ssv:Parameter name="drive.f"><ssv:Real value="1.5"/></ssv:Parameter>
            </ssv:Parameters>
          </ssv:ParameterSet>
        </ssd:ParameterValues>
      </ssd:ParameterBinding>
    </ssd:ParameterBindings>
    <ssd:Elements>
      <ssd:Component name="drive" source="resources/Sine.fmu">
        <ssd:Connectors><ssd:Connector name="y" kind="output"><ssc:Real/></ssd:Connector></ssd:Connectors>
        <ssd:ParameterBindings><ssd:ParameterBinding source="drive.ssv"/></ssd:ParameterBindings>
      </ssd:Component>
      <ssd:Component name="filter" source="resources/FirstOrder.fmu">
        <ssd:Connectors><ssd:Connector name="u" kind="input"><ssc:Real/></ssd:Connector></ssd:Connectors>
      </ssd:Component>
    </ssd:Elements>
    <ssd:Connections>
      <ssd:Connection startElement="drive" startConnector="y" endElement="filter" endConnector="u"/>
    </ssd:Connections>
  </ssd:System>
  <ssd:DefaultExperiment startTime="0" stopTime="2">
    <ssd:Annotations>
      <ssc:Annotation type="com.opensimulationplatform">
        <osp:Algorithm><osp:FixedStepAlgorithm baseStepSize="1e-2"/></osp:Algorithm>
      </ssc:Annotation>
    </ssd:Annotations>
  </ssd:DefaultExperiment>
</ssd:SystemStructureDescription>
"""

DRIVE_SSV = """\
<?xml version="1.0" encoding="UTF-8"?>
<ssv:ParameterSet xmlns:ssv="http://ssp-standard.org/SSP1/SystemStructureParameterValues" version="1.0" name="drive">
  <ssv:Parameters>
    <ssv:Parameter name="amplitude"><ssv:Real value="2"/></ssv:Parameter>
    <ssv:Parameter name="f"><ssv:Real value="1"/></ssv:Parameter>
  </ssv:Parameters>
</ssv:ParameterSet>
"""


def foreign_folder(root: Path, built_fmus, ssd: str = FOREIGN_SSD) -> Path:
    (root / "resources").mkdir(parents=True)
    for name in ("Sine", "FirstOrder"):
        shutil.copy(built_fmus[name], root / "resources" / f"{name}.fmu")
    (root / "SystemStructure.ssd").write_text(ssd)
    (root / "drive.ssv").write_text(DRIVE_SSV)
    return root


def test_another_tools_ssp_folder_becomes_a_scenario(built_fmus, tmp_path):
    scenario = load_scenario(foreign_folder(tmp_path / "system", built_fmus))
    # .ssv file first, then the system level binding, which takes priority (SSP 1.0, 5.3.3)
    assert scenario.components["drive"].parameters == {"amplitude": 2.0, "f": 1.5}
    assert scenario.components["filter"].parameters == {"T": 0.25}
    assert [str(c) for c in scenario.connections] == ["drive.y -> filter.u"]
    assert (scenario.experiment.start, scenario.experiment.stop, scenario.experiment.step) == (0.0, 2.0, 0.01)
    assert scenario.experiment.algorithm == "gauss-seidel"  # the scenario default: SSP 1.0 names none
    assert scenario.record is None

    result = run(scenario)  # the closed form of the lag's step response checks what was bound
    t = result.time
    drive = 2.0 * np.sin(2 * math.pi * 1.5 * t)
    assert np.allclose(result["drive.y"], drive, rtol=0, atol=1e-12)
    # FirstOrder's default k; Gauss-Seidel steps the drive first, so over [t, t + h] the lag holds
    # the drive's new output u(t + h): y(t + h) = a y(t) + k (1 - a) u(t + h), a = exp(-h/T)
    k, T, h = math.sqrt(2.0), 0.25, 0.01
    a, lag = math.exp(-h / T), [0.0]
    for u in drive[1:]:
        lag.append(a * lag[-1] + k * (1 - a) * u)
    assert np.allclose(result["filter.y"], lag, rtol=0, atol=1e-12)


def test_unsupported_or_wrong_ssd_lists_every_problem_with_its_line(built_fmus, tmp_path):
    broken = (FOREIGN_SSD
              .replace('endConnector="u"/>', 'endConnector="u"><ssc:IntegerMappingTransformation>'
                       '<ssc:MapEntry source="1" target="2"/></ssc:IntegerMappingTransformation></ssd:Connection>')
              .replace('name="filter.T"', 'name="filter.TT"')
              .replace('stopTime="2"', ""))
    folder = foreign_folder(tmp_path / "system", built_fmus, broken)
    ssd = folder / "SystemStructure.ssd"
    lines = broken.splitlines()
    line_of = {key: next(i + 1 for i, text in enumerate(lines) if key in text)
               for key in ("IntegerMappingTransformation", "filter.TT", "DefaultExperiment startTime")}
    with pytest.raises(ScenarioError) as caught:
        load_scenario(folder)
    assert caught.value.problems == [
        f"{ssd}:{line_of['IntegerMappingTransformation']}: connection drive.y -> filter.u: "
        "IntegerMappingTransformation is not supported (only one LinearTransformation)",
        f"{ssd}:{line_of['DefaultExperiment startTime']}: DefaultExperiment stopTime is missing: "
        "a scenario needs a stop time",
    ]

    # with those two fixed, the scenario validator's problem is re-pointed at the SSD line too
    ssd.write_text(broken.replace('startTime="0"', 'startTime="0" stopTime="2"')
                   .replace('<ssc:IntegerMappingTransformation><ssc:MapEntry source="1" target="2"/>'
                            "</ssc:IntegerMappingTransformation>", ""))
    with pytest.raises(ScenarioError, match=rf"^{ssd}:{line_of['filter.TT']}: components.filter.parameters.TT: "
                                            r"filter has no parameter or input 'TT' \(did you mean filter.T\?\)$"):
        load_scenario(folder)


def test_ssd_against_the_schema_is_refused_with_lines(built_fmus, tmp_path):
    folder = foreign_folder(tmp_path / "system", built_fmus, FOREIGN_SSD.replace(' kind="input"', ""))
    line = next(i + 1 for i, text in enumerate(FOREIGN_SSD.splitlines()) if 'kind="input"' in text)
    with pytest.raises(ScenarioError, match=rf"SystemStructure.ssd:{line}: not valid SSP 1.0: .*'kind' is required"):
        load_scenario(folder)


# The same five mistakes, made once in a scenario file and once in the SSD exported from it, and the
# key of the problem each must give; the SSD line named is the one of the element holding the mistake.
SAME_MISTAKES = [  # (TOML before, after), (SSD before, after), key
    (("m1 = 6e-4", "m11 = 6e-4"), ('name="m1">', 'name="m11">'), "components.plant.parameters.m11"),
    (("f = 3.0", 'f = "fast"'), ('<ssv:Real value="3.0"/>', '<ssv:String value="fast"/>'),
     "components.source.parameters.f"),
    (('"source.y -> plant.u"', '"source.y -> plant.uu"'), ('endConnector="u"', 'endConnector="uu"'), "connections"),
    (('"plant.vx"', '"plant.vxx"'), ('name="plant.vx"', 'name="plant.vxx"'), "record.variables"),
    (("interval = 4e-3", "interval = 3e-3"), ('interval="0.004"', 'interval="0.003"'), "record.interval"),
]


def _broken(text: str, edits) -> str:
    for before, after in edits:
        assert text.count(before) == 1, before
        text = text.replace(before, after)
    return text


def _by_key(lines: list[str], label) -> dict[str, tuple[int, str]]:
    """{problem key: (line, whole message without its place)}, every line being `label:LINE: key: ...`."""
    found = [re.fullmatch(rf"{re.escape(str(label))}:(\d+): (([\w.]+): .*)", line) for line in lines]
    assert all(found), lines
    return {match.group(3): (int(match.group(1)), match.group(2)) for match in found}


def test_the_same_mistakes_in_toml_and_ssp_give_the_same_problems_from_one_validator(
        every_kind, tmp_path, monkeypatch):
    folder = tmp_path / "ssp"
    with zipfile.ZipFile(write_ssp(load_scenario(every_kind), tmp_path / "every_kind.ssp")) as zf:
        zf.extractall(folder)
    ssd = folder / "SystemStructure.ssd"
    ssd_text = _broken(ssd.read_text(), [ssd_edit for _, ssd_edit, _ in SAME_MISTAKES])
    ssd.write_text(ssd_text)
    toml = tmp_path / "broken.toml"
    toml_text = _broken(every_kind.read_text(), [toml_edit for toml_edit, _, _ in SAME_MISTAKES])
    toml.write_text(toml_text)

    specs, real_validate = [], Validator.scenario
    monkeypatch.setattr(Validator, "scenario", lambda self, *a: specs.append(self.spec) or real_validate(self, *a))
    problems = {}
    for path in (toml, folder):
        with pytest.raises(ScenarioError) as caught:
            load_scenario(path)
        problems[path] = caught.value.problems
    assert len(specs) == 2  # both front ends hand their spec to the one validator

    from_toml, from_ssd = _by_key(problems[toml], toml), _by_key(problems[folder], ssd)
    assert sorted(from_toml) == sorted(from_ssd) == sorted(key for _, _, key in SAME_MISTAKES)
    ssd_lines = ssd_text.splitlines()
    for (_, toml_wrong), (_, ssd_wrong), key in SAME_MISTAKES:
        assert from_toml[key][1] == from_ssd[key][1]  # word for word
        assert toml_wrong in toml_text.splitlines()[from_toml[key][0] - 1], key
        line = from_ssd[key][0]  # the element's start tag, or the value element just inside it
        assert ssd_wrong in ssd_lines[line - 1] or ssd_wrong in ssd_lines[line], key
