"""docs/architecture.md's import map is the code's: the package-level import graph, computed here
from the sources (lazy imports inside functions included), must equal the documented one, and
every import must point to a lower documented layer."""

import ast
import re
from pathlib import Path

from tests.fixtures.paths import ROOT

DOC = (ROOT / "docs" / "architecture.md").read_text()
TOPS = ("orchestrator", "antiresonance")
FOLDERS = {"orchestrator": "orchestrator", "antiresonance": "antiresonance",  # package -> its folder
           "antiresonance.blocks": "blocks", "antiresonance.scenarios": "scenarios"}


def _unit(module: str) -> str | None:
    """The documented unit of a module: a first-level package or module of a top package."""
    parts = module.split(".")
    if parts[0] not in TOPS:
        return None
    return ".".join(parts[:2])


def _imported(path: Path, package: str):
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            yield from (alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom):
            if not node.level:
                yield node.module
                continue
            base = package.split(".")[: len(package.split(".")) - node.level + 1]
            if node.module:
                yield ".".join([*base, node.module])
            else:
                yield from (".".join([*base, alias.name]) for alias in node.names)


def code_graph() -> dict[str, set[str]]:
    graph: dict[str, set[str]] = {}
    for prefix, folder in FOLDERS.items():
        for path in (ROOT / folder).rglob("*.py"):
            if prefix == "antiresonance" and path.relative_to(ROOT / folder).parts[0] in ("blocks", "scenarios"):
                continue
            module = ".".join([prefix, *path.relative_to(ROOT / folder).with_suffix("").parts])
            package = module.removesuffix(".__init__") if path.name == "__init__.py" else module.rsplit(".", 1)[0]
            source = _unit(module.removesuffix(".__init__"))
            if source in TOPS:  # the top packages' own __init__ modules
                continue
            graph.setdefault(source, set())
            for target in filter(None, map(_unit, _imported(path, package))):
                if target != source:
                    graph[source].add(target)
    return graph


def _full(name: str) -> str:
    return name if name.split(".")[0] in TOPS else f"orchestrator.{name}"


def documented_graph() -> dict[str, set[str]]:
    block = re.search(r"```imports\n(.*?)```", DOC, re.S).group(1)
    graph = {}
    for line in block.strip().splitlines():
        source, _, targets = line.partition("->")
        graph[_full(source.strip())] = {_full(t.strip()) for t in targets.split(",") if t.strip()}
    return graph


def documented_layers() -> dict[str, int]:
    block = re.search(r"```layers\n(.*?)```", DOC, re.S).group(1)
    return {_full(name): int(level) for level, *names in map(str.split, block.strip().splitlines()) for name in names}


def test_the_documented_import_map_is_the_code_s():
    code, documented = code_graph(), documented_graph()
    assert sorted(code) == sorted(documented)
    for unit in code:
        assert code[unit] == documented[unit], unit


def test_every_import_points_to_a_lower_layer():
    layers, graph = documented_layers(), code_graph()
    assert set(layers) == set(graph) | {t for targets in graph.values() for t in targets}
    upward = [f"{a} -> {b}" for a, targets in graph.items() for b in targets if layers[b] >= layers[a]]
    assert not upward


def test_the_orchestrator_knows_no_block_and_not_the_paper():
    assert not [unit for unit, targets in code_graph().items()
                if unit.startswith("orchestrator.") and any(t.startswith("antiresonance") for t in targets)]


def test_the_graph_sees_lazy_imports():
    # orchestrator.sweep.variant imports the master inside its worker function only
    assert "orchestrator.master" in code_graph()["orchestrator.sweep"]
