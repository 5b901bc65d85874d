"""Broken inputs as an attacker would write them, generated (hypothesis): scenario files, sweep
files and SSP archives, each mutated from a valid one (values of any type and size, keys removed
or invented, connection texts, raw bytes inserted, XML attributes and elements changed, zip entries
flipped, renamed, truncated). `orchestrator validate` must answer every one with exit 0 or 2 and
only one-line `error:`/`warning:` messages naming the file: never a traceback, never a hang
(pytest-timeout). 350 inputs per run.
"""

from __future__ import annotations

import copy
import io
import re
import tomllib
import zipfile
from pathlib import Path

import pytest
import tomli_w
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from orchestrator.cli import main
from tests.fixtures.paths import SCENARIOS

FUZZ = settings(max_examples=130, deadline=None, database=None, derandomize=True,
                suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture])

# values of every TOML type, including the awkward ones
ATOMS = st.one_of(
    st.integers(), st.integers(min_value=-(2**63), max_value=2**63 - 1),
    st.floats(allow_nan=True, allow_infinity=True), st.sampled_from([0.0, -0.0, 1e-300, 1e300, 5e-324]),
    st.booleans(), st.text(max_size=40), st.sampled_from(["", "a.b", "source.y -> plant.u", "->", "x" * 300]),
)
VALUES = st.recursive(ATOMS, lambda inner: st.one_of(st.lists(inner, max_size=4),
                                                      st.dictionaries(st.text(max_size=8), inner, max_size=4)),
                      max_leaves=12)


def _paths(doc, prefix=()):
    """Every key path of a nested dict/list document."""
    items = doc.items() if isinstance(doc, dict) else enumerate(doc) if isinstance(doc, list) else ()
    for key, value in items:
        yield (*prefix, key)
        yield from _paths(value, (*prefix, key))


def _container(doc, path):
    for key in path[:-1]:
        doc = doc[key]
    return doc


@st.composite
def mutated(draw, base: dict):
    """`base` with 1-3 changes: a value replaced, a key deleted, or a key added anywhere."""
    doc = copy.deepcopy(base)
    for _ in range(draw(st.integers(1, 3))):
        paths = list(_paths(doc))
        action = draw(st.sampled_from(["replace", "delete", "add"]))
        if not paths or action == "add":
            target = doc if not paths else draw(st.sampled_from([doc, *[_container(doc, p)[p[-1]] for p in paths]]))
            if isinstance(target, dict):
                target[draw(st.text(min_size=1, max_size=12))] = draw(VALUES)
            elif isinstance(target, list):
                target.append(draw(VALUES))
            continue
        path = draw(st.sampled_from(paths))
        parent = _container(doc, path)
        if action == "delete":
            del parent[path[-1]]
        else:
            parent[path[-1]] = draw(VALUES)
    return doc


@st.composite
def toml_text(draw, base: dict):
    doc = draw(mutated(base))
    try:
        data = tomli_w.dumps(doc).encode()
    except (ValueError, TypeError):  # e.g. NaN keys tomli-w refuses: the unmutated document then
        data = tomli_w.dumps(base).encode()
    if draw(st.integers(0, 4)) == 0:  # raw bytes too: syntax errors, invalid UTF-8, NULs
        at = draw(st.integers(0, len(data)))
        data = data[:at] + draw(st.binary(min_size=1, max_size=12)) + data[at:]
    return data


def assert_mostly_broken(codes: list[int], at_least: int) -> None:
    """A fuzzer whose inputs were all valid would prove nothing: most must be refused."""
    assert len(codes) >= at_least and codes.count(2) >= 0.4 * len(codes), (len(codes), codes.count(2))


def validate(path: Path, capsys) -> tuple[int, list[str]]:
    code = main(["validate", str(path)])  # any exception escaping is a failure of the test
    captured = capsys.readouterr()
    return code, captured.err.splitlines()


def assert_clean_answer(code: int, err: list[str], path: Path) -> None:
    assert code in (0, 2), (code, err)
    assert not any("Traceback" in line for line in err)
    assert all(line.startswith(("error: ", "warning: ")) for line in err), err
    errors = [line for line in err if line.startswith("error: ")]
    assert (code == 2) == bool(errors), (code, err)
    assert all(path.name in line for line in errors), errors  # each names the file


def fuzz(strategy, path: Path, capsys, examples: int, prepare=lambda data: data) -> None:
    """Validate `examples` generated inputs written to `path`: each a clean answer, most refused."""
    codes = []

    @settings(FUZZ, max_examples=examples)
    @given(data=strategy)
    def check(data):
        path.write_bytes(prepare(data))
        code, err = validate(path, capsys)
        assert_clean_answer(code, err, path)
        codes.append(code)

    check()
    assert_mostly_broken(codes, examples)


def _base_scenario(fmus: dict[str, Path]) -> dict:
    doc = tomllib.loads((SCENARIOS / "fig2_sine_2hz.toml").read_text())
    doc["components"]["source"]["fmu"] = str(fmus["Sine"])
    doc["components"]["plant"]["fmu"] = str(fmus["Swimmer"])
    doc["record"] = {"variables": ["plant.vx", "plant.phi1"], "interval": 2e-3}
    return doc


@pytest.fixture(scope="module")
def base_scenario(built_fmus):
    return _base_scenario(built_fmus)


@pytest.fixture(scope="module")
def scenario_file(base_scenario, tmp_path_factory):
    path = tmp_path_factory.mktemp("base") / "base_scenario.toml"
    path.write_text(tomli_w.dumps(base_scenario))
    return path


def test_the_unmutated_inputs_are_valid(scenario_file, tmp_path, capsys, ssp_archive):
    assert validate(scenario_file, capsys)[0] == 0
    sweep = tmp_path / "sweep.toml"
    sweep.write_text(tomli_w.dumps(_base_sweep(scenario_file)))
    assert validate(sweep, capsys)[0] == 0
    assert validate(ssp_archive, capsys)[0] == 0


@pytest.mark.timeout(900)
def test_broken_scenario_files(base_scenario, tmp_path, capsys):
    fuzz(toml_text(base_scenario), tmp_path / "fuzzed_scenario.toml", capsys, 130)


def _base_sweep(scenario: Path) -> dict:
    return {"scenario": str(scenario), "experiment": {"stop": 1.0},
            "vary": {"source.f": {"linspace": [1.0, 2.0, 3]}, "r": [0.5, 1.0]},
            "constants": {"m_o": 4.3e-4},
            "derive": {"plant.m1": "(2*r + 1) * m_o", "source.amplitude": "3e-5 * sqrt(r)"},
            "metrics": {"speed": {"kind": "mean_abs", "signal": "plant.vx", "window": 1.0, "frequency": "source.f"},
                        "lag": {"kind": "phase_lag_deg", "signal": "plant.phi1", "reference": "plant.vx",
                                "window": 1.0, "frequency_of": "plant.phi1"}}}


@pytest.mark.timeout(900)
def test_broken_sweep_files(scenario_file, tmp_path, capsys):
    def as_sweep(data: bytes) -> bytes:  # validate reads a file as a sweep by its top-level key
        return data if data.lstrip().startswith(b"scenario") else f"scenario = {str(scenario_file)!r}\n".encode() + data

    fuzz(toml_text(_base_sweep(scenario_file)), tmp_path / "fuzzed_sweep.toml", capsys, 130, as_sweep)


@pytest.fixture(scope="module")
def ssp_archive(scenario_file, tmp_path_factory):
    path = tmp_path_factory.mktemp("ssp") / "base.ssp"
    assert main(["export", str(scenario_file), "--ssp", str(path)]) == 0
    return path


def _entries(archive: Path) -> list[tuple[zipfile.ZipInfo, bytes]]:
    with zipfile.ZipFile(archive) as zf:
        return [(info, zf.read(info)) for info in zf.infolist()]


@st.composite
def ssd_text(draw, ssd: str) -> bytes:
    """The SSD with attribute values, element names or snippets changed."""
    for _ in range(draw(st.integers(1, 3))):
        attributes = list(re.finditer(r'(\w+)="([^"]*)"', ssd))
        kind = draw(st.sampled_from(["attribute", "drop", "snippet"]))
        if kind == "attribute":
            match = draw(st.sampled_from(attributes))
            value = draw(st.one_of(st.text(max_size=20), st.sampled_from(["", "nan", "inf", "-1", "1e400",
                                                                        "../x", "a.b.c", "&bad;"])))
            value = value.replace("&", "&amp;" if draw(st.booleans()) else "&").replace('"', "&quot;")
            ssd = ssd[:match.start(2)] + value + ssd[match.end(2):]
        elif kind == "drop":
            match = draw(st.sampled_from(attributes))
            ssd = ssd[:match.start()] + ssd[match.end():]
        else:
            at = draw(st.sampled_from([m.start() for m in re.finditer("<", ssd)]))
            snippet = draw(st.sampled_from(['<ssc:Variable/>', '<!DOCTYPE x [<!ENTITY a "aaaa">]>', '&a;',
                                            '<ssd:Connection/>', '</ssd:System>', '<ssv:Real value="x"/>',
                                            '<ssd:Connector name="" kind="input"/>', '\x01', '<![CDATA[x]]>']))
            ssd = ssd[:at] + snippet + ssd[at:]
    return ssd.encode("utf-8", errors="surrogatepass")


@st.composite
def ssp_bytes(draw, entries):
    """The archive with its SSD changed, or its zip structure damaged."""
    entries = list(entries)
    kind = draw(st.sampled_from(["ssd", "ssd", "bytes", "truncate", "name", "flags"]))
    if kind == "ssd":
        index = next(i for i, (info, _) in enumerate(entries) if info.filename == "SystemStructure.ssd")
        entries[index] = (entries[index][0], draw(ssd_text(entries[index][1].decode())))
    elif kind == "name":
        index = draw(st.integers(0, len(entries) - 1))
        info = copy.copy(entries[index][0])
        info.filename = draw(st.sampled_from(["../escape.fmu", "/abs/Sine.fmu", "resources/../../x", "",
                                              "resources/", "a" * 300, "SystemStructure.ssd"]))
        entries[index] = (info, entries[index][1])
    elif kind == "flags":
        index = draw(st.integers(0, len(entries) - 1))
        info = copy.copy(entries[index][0])
        info.external_attr = draw(st.sampled_from([0o120777 << 16, 0o040755 << 16, 0]))  # symlink, dir, none
        entries[index] = (info, entries[index][1])
    buffer = io.BytesIO()
    with zipfile.ZipFile(buffer, "w", zipfile.ZIP_DEFLATED) as zf:
        for info, data in entries:
            if info.filename:
                zf.writestr(info, data)
    data = buffer.getvalue()
    if kind == "bytes":
        for _ in range(draw(st.integers(1, 8))):
            at = draw(st.integers(0, len(data) - 1))
            data = data[:at] + bytes([draw(st.integers(0, 255))]) + data[at + 1:]
    elif kind == "truncate":
        data = data[: draw(st.integers(0, len(data) - 1))]
    return data


@pytest.mark.timeout(900)
def test_broken_ssp_archives(ssp_archive, tmp_path, capsys):
    fuzz(ssp_bytes(_entries(ssp_archive)), tmp_path / "fuzzed.ssp", capsys, 90)
