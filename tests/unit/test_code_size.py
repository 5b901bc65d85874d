"""Small modules with one job each: no source module over 400 lines, no function over 50."""

import ast

import pytest

from tests.fixtures.paths import ROOT

SOURCES = sorted(p for top in ("orchestrator", "antiresonance", "blocks") for p in (ROOT / top).rglob("*.py"))
MAX_MODULE_LINES, MAX_FUNCTION_LINES = 400, 50


def _functions(tree):
    for node in ast.walk(tree):
        if isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef):
            yield node


@pytest.mark.parametrize("path", SOURCES, ids=lambda p: str(p.relative_to(ROOT)))
def test_module_and_function_sizes(path):
    text = path.read_text()
    assert len(text.splitlines()) <= MAX_MODULE_LINES
    long = [f"{f.name} ({f.end_lineno - f.lineno + 1} lines, line {f.lineno})"
            for f in _functions(ast.parse(text)) if f.end_lineno - f.lineno + 1 > MAX_FUNCTION_LINES]
    assert not long


def test_the_size_check_sees_the_sources():
    assert len(SOURCES) > 80 and ROOT / "orchestrator" / "master" / "run.py" in SOURCES
