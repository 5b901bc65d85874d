"""A bug in the orchestrator is not a user error nor an FMU's failure: `run` and `sweep` stop with
exit 70 and one line naming the bug and the file its traceback was written to; a sweep keeps the
variants it finished. An FMU's own failure stays a row of the sweep."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from orchestrator import cli
from orchestrator.errors import FmiError
from orchestrator.sweep import variant as variant_module
from tests.fixtures.c_fmus.scenarios import scenario_text

SWEEP = """scenario = "s.toml"
[vary]
"lin.a" = [-1.0, -2.0, -3.0]
[metrics]
y = { kind = "mean", signal = "lin.y", window = 0.2, frequency = 10.0 }
"""


def write_scenario(c_fmus, folder: Path) -> Path:
    text = scenario_text({"lin": (c_fmus["LinearSystem"], {"x_start": 1.0})}, stop=0.5, step=0.1)
    (folder / "s.toml").write_text(text)
    (folder / "sweep.toml").write_text(SWEEP)
    return folder / "s.toml"


def assert_internal_error(code: int, err: str, kind: str) -> Path:
    assert code == 70, err
    (line,) = [line for line in err.strip().splitlines() if line.startswith("error:")]  # (and a warning)
    assert "Traceback" not in err and line.startswith("error: internal error, a bug in the orchestrator")
    assert f"{kind}: planted bug" in line
    path = Path(re.search(r"the traceback is in (\S+);", line).group(1))
    assert "Traceback (most recent call last)" in path.read_text() and f"{kind}: planted bug" in path.read_text()
    path.unlink()
    return path


def test_a_bug_during_a_run_exits_70_with_the_traceback_in_a_file(c_fmus, tmp_path, capsys, monkeypatch):
    import orchestrator.master

    def buggy(*args, **kwargs):
        raise TypeError("planted bug")

    monkeypatch.setattr(orchestrator.master, "run", buggy)
    code = cli.main(["run", str(write_scenario(c_fmus, tmp_path)), "--out", str(tmp_path / "out")])
    assert_internal_error(code, capsys.readouterr().err, "TypeError")


def test_a_bug_in_a_sweep_variant_is_no_failed_row_but_exit_70(c_fmus, tmp_path, capsys, monkeypatch):
    write_scenario(c_fmus, tmp_path)
    calls = []
    real = variant_module.evaluate_metrics

    def buggy(result, metrics, values):
        calls.append(values)
        if len(calls) == 2:
            raise AssertionError("planted bug")
        return real(result, metrics, values)

    monkeypatch.setattr(variant_module, "evaluate_metrics", buggy)
    out = tmp_path / "out"
    code = cli.main(["sweep", str(tmp_path / "sweep.toml"), "--out", str(out), "--workers", "1"])
    assert_internal_error(code, capsys.readouterr().err, "AssertionError")
    # the variants finished are kept, never the one with the bug (of 3: the third may have finished in
    # the worker process before the bug reached the parent)
    assert 1 <= len(list((out / ".sweep-cache").glob("*.json"))) <= 2


def test_an_fmu_failure_stays_the_variants_row(c_fmus, tmp_path, monkeypatch):
    write_scenario(c_fmus, tmp_path)

    def failing(*args, **kwargs):
        raise FmiError("fmi2DoStep", "fmi2Error", "lin", 0.1, "planted")

    import orchestrator.master

    monkeypatch.setattr(orchestrator.master, "run", failing)
    from orchestrator.loading import load_sweep
    from orchestrator.sweep.run import run_sweep

    summary = run_sweep(load_sweep(tmp_path / "sweep.toml"), tmp_path / "out", workers=1, progress=False)
    assert [row["status"] for row in summary.rows] == ["failed"] * 3
    assert all("lin: fmi2DoStep returned fmi2Error at t = 0.1 s: planted" in row["message"] for row in summary.rows)


@pytest.mark.parametrize("kind", [TypeError, KeyError, ZeroDivisionError])
def test_run_variant_lets_bugs_through(kind, monkeypatch):
    import orchestrator.master

    def buggy(*args, **kwargs):
        raise kind("planted bug")

    monkeypatch.setattr(orchestrator.master, "run", buggy)
    job = variant_module.VariantJob(scenario=None, metrics=(), values={})  # type: ignore[arg-type]
    monkeypatch.setattr(variant_module, "_with_shipped_fmus", lambda scenario, shipped: scenario)
    with pytest.raises(kind):
        variant_module.run_variant(job)
