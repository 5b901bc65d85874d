"""`orchestrator build`: reproducible archives, up-to-date detection, generic bundling, errors."""

from __future__ import annotations

import re
import shutil
import zipfile
from pathlib import Path

import pytest

from orchestrator.build import build_blocks, find_blocks, fmu_guid
from orchestrator.cli import main
from orchestrator.errors import BuildError, UserError
from tests.fixtures.paths import ROOT

PROJECT_BLOCKS = ROOT / "blocks"

GAIN_BLOCK = '''
from pythonfmu import Fmi2Causality, Fmi2Initial, Fmi2Slave, Real
from gain_math import scaled


class BuildTestGain(Fmi2Slave):
    direct_feedthrough = {"y": ("u",)}

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.u = 0.0
        self.y = 0.0
        self.register_variable(Real("u", causality=Fmi2Causality.input, description="input [1]"))
        self.register_variable(Real("y", causality=Fmi2Causality.output, initial=Fmi2Initial.exact,
                                    description="output [1]"))

    def do_step(self, current_time, step_size):
        self.y = scaled(self.u)
        return True
'''


def write_gain_project(root: Path) -> Path:
    """A project layout root/blocks with one block that imports a helper importing another."""
    blocks = root / "blocks"
    blocks.mkdir(parents=True)
    (blocks / "BuildTestGain.py").write_text(GAIN_BLOCK)
    (blocks / "gain_math.py").write_text("import math\nfrom gain_constants import GAIN\n\n\n"
                                         "def scaled(u):\n    return GAIN * u\n")
    (blocks / "gain_constants.py").write_text("GAIN = 3.0\n")
    (blocks / "gain_unused.py").write_text("UNUSED = 1\n")
    return blocks


@pytest.fixture(scope="module")
def project_copy(tmp_path_factory):
    """The project's blocks/ copied, so that edits by others during the session cannot interfere."""
    blocks = tmp_path_factory.mktemp("copy") / "blocks"
    shutil.copytree(PROJECT_BLOCKS, blocks, ignore=shutil.ignore_patterns("__pycache__"))
    return blocks


def test_two_builds_of_the_same_sources_are_byte_identical(project_copy, tmp_path):
    first = build_blocks(project_copy, tmp_path / "a")
    second = build_blocks(project_copy, tmp_path / "b", force=True)
    assert [o.name for o in first] == ["FirstOrder", "Rio", "Sine", "Swimmer", "Swimmer4", "Swimmer5"]
    assert all(o.built for o in first + second)
    for a, b in zip(first, second, strict=True):
        assert a.path.read_bytes() == b.path.read_bytes(), a.name
    with zipfile.ZipFile(first[3].path) as fmu:
        names = fmu.namelist()
        xml = fmu.read("modelDescription.xml").decode()
        assert names == sorted(names)
        assert {info.date_time for info in fmu.infolist()} == {(1980, 1, 1, 0, 0, 0)}
    assert "generationDateAndTime" not in xml
    assert re.search(r'guid="[0-9a-f]{8}-[0-9a-f]{4}-[0-9a-f]{4}-[0-9a-f]{4}-[0-9a-f]{12}"', xml)


def test_each_fmu_bundles_the_helpers_it_imports_and_the_requirements(project_copy, tmp_path):
    outcomes = {o.name: o.path for o in build_blocks(project_copy, tmp_path)}
    swimmer = {"chain_dynamics.py", "swimmer_slave.py"}  # every n-link swimmer: one slave module, one model
    expected = {"Swimmer": swimmer, "Swimmer4": swimmer, "Swimmer5": swimmer, "Rio": {"rio_dynamics.py"},
                "FirstOrder": {"lag_filter.py"}}
    helpers = {"chain_dynamics.py", "swimmer_slave.py", "rio_dynamics.py", "lag_filter.py"}
    for name, path in outcomes.items():
        with zipfile.ZipFile(path) as fmu:
            resources = {n.removeprefix("resources/") for n in fmu.namelist() if n.count("/") == 1}
        assert f"{name}.py" in resources and "requirements.txt" in resources
        assert resources & helpers == expected.get(name, set()), name


def test_helpers_are_followed_transitively_and_no_block_is_known_by_name(tmp_path):
    blocks = write_gain_project(tmp_path)
    (block,) = find_blocks(blocks)
    assert block.name == "BuildTestGain"
    assert [p.name for p in block.bundled] == ["gain_constants.py", "gain_math.py"]
    (outcome,) = build_blocks(blocks, tmp_path / "fmus")
    with zipfile.ZipFile(outcome.path) as fmu:
        assert {"resources/gain_math.py", "resources/gain_constants.py"} <= set(fmu.namelist())
        assert "resources/gain_unused.py" not in fmu.namelist()


def test_declared_direct_feedthrough_becomes_the_outputs_dependencies(tmp_path):
    blocks = write_gain_project(tmp_path)
    (with_declaration,) = build_blocks(blocks, tmp_path / "a")
    script = blocks / "BuildTestGain.py"
    script.write_text(script.read_text().replace('    direct_feedthrough = {"y": ("u",)}\n', ""))
    (without,) = build_blocks(blocks, tmp_path / "b")
    unknown = re.compile(r"<Outputs>\s*(<Unknown [^>]*>)")
    with zipfile.ZipFile(with_declaration.path) as fmu:  # u is variable 1, y is variable 2
        assert unknown.search(fmu.read("modelDescription.xml").decode())[1] == '<Unknown index="2" dependencies="1"/>'
    with zipfile.ZipFile(without.path) as fmu:  # FMI default: depends on every input
        assert unknown.search(fmu.read("modelDescription.xml").decode())[1] == '<Unknown index="2"/>'
    script.write_text(GAIN_BLOCK.replace('("u",)', '("z",)'))
    with pytest.raises(BuildError, match=r"direct_feedthrough: \['z'\] not inputs"):
        build_blocks(blocks, tmp_path / "c")


def test_a_touched_source_rebuilds_only_the_fmus_that_bundle_it(project_copy, tmp_path):
    blocks = tmp_path / "blocks"
    shutil.copytree(project_copy, blocks)
    out = tmp_path / "fmus"
    build_blocks(blocks, out)
    before = {p.name: p.read_bytes() for p in out.glob("*.fmu")}
    assert not any(o.built for o in build_blocks(blocks, out))  # all up to date: nothing rebuilt
    assert {p.name: p.read_bytes() for p in out.glob("*.fmu")} == before
    with (blocks / "chain_dynamics.py").open("a") as f:
        f.write("\n# touched\n")
    rebuilt = {o.name for o in build_blocks(blocks, out) if o.built}
    assert rebuilt == {"Swimmer", "Swimmer4", "Swimmer5"}
    assert (out / "Swimmer.fmu").read_bytes() != before["Swimmer.fmu"]
    assert fmu_guid(out / "Swimmer.fmu") == find_blocks(blocks)[3].guid


def test_cli_prints_one_line_per_fmu(tmp_path, capsys):
    blocks = write_gain_project(tmp_path)
    args = ["build", "--blocks", str(blocks), "--out", str(tmp_path / "fmus")]
    assert main(args) == 0
    assert re.fullmatch(r"built\s+\S*BuildTestGain\.fmu\n", capsys.readouterr().out)
    assert main(args) == 0
    assert re.fullmatch(r"up to date\s+\S*BuildTestGain\.fmu\n", capsys.readouterr().out)
    assert main([*args, "--force"]) == 0
    assert capsys.readouterr().out.startswith("built")


def test_missing_blocks_folder_is_a_user_error(tmp_path, capsys):
    with pytest.raises(UserError, match="no such blocks folder"):
        find_blocks(tmp_path / "nowhere")
    assert main(["build", "--blocks", str(tmp_path / "nowhere"), "--out", str(tmp_path)]) == 2
    assert capsys.readouterr().err.startswith("error: ")


@pytest.mark.parametrize(("source", "message"), [
    ("class Broken(Fmi2Slave):\n    def f(:\n", r"Broken\.py:2: syntax error"),
    ("from pythonfmu import Fmi2Slave\nfrom .gain_math import scaled\n\n\nclass Broken(Fmi2Slave):\n    pass\n",
     r"Broken\.py:2: relative import"),
    ("import pythonfmu\n\n\nclass Broken(pythonfmu.Fmi2Slave):\n    pass\n", r"declare the block as `class Broken"),
    ("from pythonfmu import Fmi2Slave\nimport no_such_module_anywhere\n\n\nclass Broken(Fmi2Slave):\n    pass\n",
     r"Broken\.py: pythonfmu build failed: .*no_such_module_anywhere"),
])
def test_broken_block_raises_build_error_with_one_line_cause(tmp_path, capsys, source, message):
    blocks = write_gain_project(tmp_path)
    (blocks / "Broken.py").write_text(source)
    with pytest.raises(BuildError, match=message) as caught:
        build_blocks(blocks, tmp_path / "fmus")
    assert "\n" not in str(caught.value)
    assert main(["build", "--blocks", str(blocks), "--out", str(tmp_path / "fmus")]) == 1
    assert len(capsys.readouterr().err.strip().splitlines()) == 1


def test_folder_without_blocks_is_a_build_error(tmp_path):
    (tmp_path / "helper.py").write_text("X = 1\n")
    with pytest.raises(BuildError, match="no block"):
        find_blocks(tmp_path)
