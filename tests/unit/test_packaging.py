"""What the distribution installs: every package folder of the source tree, under the two import
names `orchestrator` and `antiresonance` only, with the data the FMU library and the suite need."""

import tomllib
from pathlib import Path

from tests.fixtures.paths import ROOT

SETUPTOOLS = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]


def _folder(package: str) -> Path:
    """Where setuptools takes `package` from (the longest package-dir mapping that applies)."""
    mapping = SETUPTOOLS.get("package-dir", {})
    for prefix in sorted(mapping, key=len, reverse=True):
        if package == prefix or package.startswith(prefix + "."):
            return ROOT / mapping[prefix] / Path(*package[len(prefix):].split(".")[1:])
    return ROOT / Path(*package.split("."))


def _source_packages() -> set[str]:
    """Every folder holding Python modules under the folders the distribution maps."""
    found = set()
    for top in ("orchestrator", "antiresonance", *SETUPTOOLS.get("package-dir", {})):
        base = _folder(top)
        for module in base.rglob("*.py"):
            relative = module.parent.relative_to(base)
            if "__pycache__" not in relative.parts:
                found.add(".".join((top, *relative.parts)))
    return found


def test_every_package_folder_is_listed_and_every_listed_package_exists():
    listed = set(SETUPTOOLS["packages"])
    assert listed == _source_packages()
    for package in listed:
        assert (_folder(package) / "__init__.py").is_file(), package


def test_only_the_two_project_import_names_are_installed():
    assert {package.split(".")[0] for package in SETUPTOOLS["packages"]} == {"orchestrator", "antiresonance"}


def test_package_data_covers_the_scenarios_and_block_requirements():
    data = SETUPTOOLS["package-data"]
    scenarios, blocks = _folder("antiresonance.scenarios"), _folder("antiresonance.blocks")
    shipped_scenarios = {p.name for pattern in data["antiresonance.scenarios"] for p in scenarios.glob(pattern)}
    assert "paper_suite.toml" in shipped_scenarios
    non_python = {p.name for p in blocks.iterdir() if p.is_file() and p.suffix != ".py"}
    shipped = {p.name for pattern in data["antiresonance.blocks"] for p in blocks.glob(pattern)}
    assert non_python <= shipped
