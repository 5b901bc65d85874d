"""`orchestrator validate` and `orchestrator run`: broken scenarios are refused with exit code 2 and
one line per problem naming file, line and key (never a traceback); runs write result.csv."""

from __future__ import annotations

import json
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from orchestrator import cli
from orchestrator.results import read_csv
from tests.fixtures.paths import ROOT
from tests.fixtures.test_fmus import build_test_fmus, two_blocks

BROKEN = ROOT / "tests" / "fixtures" / "broken"

# file in tests/fixtures/broken -> (line, what the message must say)
BROKEN_SCENARIOS = {
    "toml_syntax": (13, r"TOML syntax error: Invalid value \(at line 13, column 8\)"),
    "missing_fmu": (9, r"components\.plant\.fmu: \.\./\.\./\.\./fmus/Swimer\.fmu: file not found"),
    "not_an_fmu": (9, r"components\.plant\.fmu: not_an_fmu\.fmu: not an FMU \(not a zip archive\)"),
    "unknown_component": (2, r"no component 'sorce' \(did you mean source\?\)"),
    "unknown_variable": (2, r"plant has no input 'uu' \(did you mean plant\.u\?\)"),
    "into_output": (2, r"plant\.phi1 is an output; a connection must end at an input"),
    "into_parameter": (2, r"plant\.m1 is a parameter; a connection must end at an input"),
    "from_input": (2, r'"plant\.u -> plant\.u": plant\.u is an input; a connection must start at an output'),
    "unknown_parameter": (6, r"source has no parameter or input 'amplitud' \(did you mean source\.amplitude\?\)"),
    "fed_twice": (3, r'plant\.u is fed twice \(also by "source\.y -> plant\.u" on line 2\)'),
    "non_numeric": (6, r"components\.source\.parameters\.f: source\.f \(Real\) must be a number, got 'fast'"),
    "non_finite": (6, r"source\.amplitude \(Real\) must be finite, got inf"),
    "wrong_boolean": (10, r"plant\.water \(Boolean\) must be true or false, got 1"),
    "stop_before_start": (13, r"experiment\.stop: stop = 1 s must be after start = 2 s"),
    "step_not_positive": (14, r"experiment\.step: step = -0\.001 s must be > 0"),
    "step_too_long": (14, r"experiment\.step: step = 2 s is longer than the run \(1 s\)"),
    "unknown_key": (15, r"experiment\.algoritm: unknown key \(did you mean algorithm\?\)"),
    "bad_algorithm": (15, r"'gauss_seidel' is not one of gauss-seidel, jacobi \(did you mean gauss-seidel\?\)"),
    "malformed_connection": (2, r"'source\.y => plant\.u' is not of the form \"instance\.output -> instance\.input\""),
    "record_unknown": (17, r"record\.variables: plant has no variable 'vz' \(did you mean plant\.vy\?\)"),
}


@pytest.fixture(scope="session")
def test_fmus() -> dict[str, Path]:
    return build_test_fmus()


def orchestrator(capsys, *argv) -> tuple[int, str, str]:
    code = cli.main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return code, out, err


def assert_refused(code: int, err: str, path: Path, line: int, pattern: str) -> None:
    assert code == 2, err
    assert "Traceback" not in err
    lines = err.strip().splitlines()
    assert lines and all(entry.startswith("error: ") for entry in lines), err
    assert any(entry.startswith(f"error: {path}:{line}: ") and re.search(pattern, entry) for entry in lines), err


@pytest.mark.parametrize("name", sorted(BROKEN_SCENARIOS))
def test_broken_scenario_is_refused_by_validate(built_fmus, capsys, name):
    line, pattern = BROKEN_SCENARIOS[name]
    path = BROKEN / f"{name}.toml"
    code, _, err = orchestrator(capsys, "validate", path)
    assert_refused(code, err, path, line, pattern)
    assert len(err.strip().splitlines()) == 1  # one problem each, and no follow-up noise


def test_run_refuses_a_broken_scenario_before_running(built_fmus, capsys, tmp_path):
    path = BROKEN / "many_problems.toml"
    code, _, err = orchestrator(capsys, "run", path, "--out", tmp_path)
    assert_refused(code, err, path, 14, r"experiment\.step: step = 0 s must be > 0")
    assert len(err.strip().splitlines()) == 4
    assert not (tmp_path / "result.csv").exists()


def generated_scenario(tmp_path: Path, first: Path, second: Path, connections: str) -> Path:
    path = tmp_path / "generated.toml"
    path.write_text(two_blocks(first, second, connections))
    return path


def test_feedthrough_loop_and_model_exchange_fmu_are_refused(test_fmus, capsys, tmp_path):
    probe = test_fmus["OrchTestProbe"]
    path = generated_scenario(tmp_path, probe, probe, '"a.y -> b.u", "b.y -> a.u"')
    code, _, err = orchestrator(capsys, "validate", path)
    assert_refused(code, err, path, 1, r"direct-feedthrough loop a\.y -> b\.u -> b\.y -> a\.u -> a\.y "
                   r"cannot be solved: iterating a step needs the FMU state, and a, b cannot")
    path = generated_scenario(tmp_path, probe, probe, "")
    path.write_text(path.read_text().replace("[components.b]", 'kind = "model-exchange"\n[components.b]'))
    code, _, err = orchestrator(capsys, "validate", path)
    assert_refused(code, err, path, 4, r"components\.a\.kind: .*OrchTestProbe\.fmu: no <ModelExchange> element")


@pytest.mark.parametrize(("setting", "pattern"), [
    ("plant.m1", r"--set plant\.m1: expected instance\.name=value"),
    ("plant.m1=abc", r"--set plant\.m1: plant\.m1 \(Real\) must be a number, got 'abc'"),
    ("plant.mass1=1e-4", r"--set plant\.mass1: plant has no parameter or input 'mass1'"),
    ("plant.water=2", r"--set plant\.water: plant\.water \(Boolean\) must be true or false, got 2"),
])
def test_bad_set_values_are_refused(built_fmus, capsys, tmp_path, setting, pattern):
    code, _, err = orchestrator(capsys, "run", ROOT / "scenarios" / "fig2_sine_2hz.toml", "--out", tmp_path,
                                "--set", setting)
    assert code == 2 and "Traceback" not in err
    assert re.search(pattern, err), err


def test_validate_accepts_a_good_scenario(built_fmus, capsys):
    code, out, err = orchestrator(capsys, "validate", ROOT / "scenarios" / "rio_negative_lag.toml")
    assert code == 0 and err == ""
    assert "3 components, 3 connections, 20000 steps of 0.002 s (gauss-seidel, linear extrapolation)" in out
    code, out, err = orchestrator(capsys, "validate", ROOT / "scenarios" / "fig2_sine_2hz.toml")
    assert code == 0 and "2 components, 1 connection, 10000 steps of 0.001 s (gauss-seidel)" in out


def probe_scenario(test_fmus, tmp_path: Path, parameters: str) -> Path:
    path = tmp_path / "probe.toml"
    path.write_text(f"""[components.probe]
fmu = "{test_fmus["OrchTestProbe"]}"
parameters = {{ {parameters} }}
[experiment]
stop = 2.0
step = 1e-3
""")
    return path


def test_run_writes_result_csv_and_plot_and_applies_set(test_fmus, capsys, tmp_path):
    scenario = probe_scenario(test_fmus, tmp_path, "count = 2")
    code, out, err = orchestrator(capsys, "run", scenario, "--out", tmp_path / "out", "--set", "probe.negate=true",
                                  "--plot")
    assert code == 0, err
    assert "warning: " in err and "probe.u is not connected" in err
    result = read_csv(tmp_path / "out" / "result.csv")
    assert result.columns == ["time", "probe.y"] and len(result) == 2001
    np.testing.assert_allclose(result["probe.y"][1:], -2 * result.time[1:], rtol=1e-14)
    assert (tmp_path / "out" / "result.png").stat().st_size > 1000
    code, *_ = orchestrator(capsys, "run", scenario, "--out", tmp_path / "out")  # no --plot: the old one goes
    assert code == 0 and not (tmp_path / "out" / "result.png").exists()


def test_the_run_script_ends_by_quick_exit_with_its_output_and_files_complete(test_fmus, tmp_path):
    """`run` ends by os._exit (cli.entry, Command.quick_exit): what it printed and wrote is all there."""
    scenario = probe_scenario(test_fmus, tmp_path, "count = 2")
    done = subprocess.run([sys.executable, "-m", "orchestrator.cli", "run", str(scenario), "--out",
                           str(tmp_path / "out")], capture_output=True, text=True, cwd=ROOT)
    assert done.returncode == 0, done.stderr
    assert re.fullmatch(r"wrote \S+result\.csv: 2001 rows, 2000 steps in \d+\.\d\d s\n", done.stdout)
    meta = json.loads((tmp_path / "out" / "result.json").read_text())
    assert meta["outcome"] == {"status": "completed"} and meta["rows"] == 2001
    assert len(read_csv(tmp_path / "out" / "result.csv")) == 2001


def test_discard_at_one_second_exits_1_and_keeps_the_rows_up_to_it(test_fmus, capsys, tmp_path):
    scenario = probe_scenario(test_fmus, tmp_path, "discard_time = 1.0")
    code, out, err = orchestrator(capsys, "run", scenario, "--out", tmp_path / "out")
    assert code == 1 and "Traceback" not in err
    errors = [line for line in err.splitlines() if line.startswith("error: ")]
    assert errors == ["error: run stopped at t = 1 s: probe: fmi2DoStep returned fmi2Discard in the step from "
                      "t = 1 s to 1.001 s"]
    result = read_csv(tmp_path / "out" / "result.csv")
    assert len(result) == 1001 and result.time[-1] == pytest.approx(1.0)
    np.testing.assert_allclose(result["probe.y"][1:], result.time[1:], rtol=1e-13)


def test_console_script_refuses_without_traceback(built_fmus):
    done = subprocess.run([sys.executable, "-m", "orchestrator.cli", "validate", str(BROKEN / "into_output.toml")],
                          capture_output=True, text=True, cwd=ROOT)
    assert done.returncode == 2 and "Traceback" not in done.stderr
    assert re.fullmatch(r"error: .*into_output\.toml:2: connections: .*must end at an input\n", done.stderr)
