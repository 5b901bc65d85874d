"""A sweep file's [experiment] numerics keep their type: max_iterations and extrapolation are
integers, as in a scenario file (they were turned into floats, and max_iterations = 100 was refused
as "got 100.0")."""

from __future__ import annotations

import pytest

from orchestrator.errors import ScenarioError
from orchestrator.loading import load_sweep
from tests.fixtures.c_fmus.scenarios import scenario_text


def sweep_file(tmp_path, c_fmus, experiment: str):
    (tmp_path / "s.toml").write_text(scenario_text({"c": (c_fmus["Counter"], {})}))
    path = tmp_path / "w.toml"
    path.write_text('scenario = "s.toml"\n[vary]\n"c.stop_at" = [0.5, 0.6]\n'
                    '[metrics]\nm = { kind = "mean", signal = "c.time_out", window = 0.5 }\n'
                    f"[experiment]\n{experiment}\n")
    return path


def test_integer_numerics_stay_integers(c_fmus, tmp_path):
    sweep = load_sweep(sweep_file(tmp_path, c_fmus, "max_iterations = 100\nextrapolation = 1\nloop_tolerance = 1e-8"))
    exp = sweep.scenario.experiment
    assert (exp.max_iterations, exp.extrapolation, exp.loop_tolerance) == (100, 1, 1e-8)
    assert type(exp.max_iterations) is int and type(exp.extrapolation) is int


def test_numerics_are_refused_by_the_scenario_files_rules(c_fmus, tmp_path):
    path = sweep_file(tmp_path, c_fmus, 'max_iterations = 2.5\ntolerance = "x"\nmin_step = inf')
    with pytest.raises(ScenarioError) as caught:
        load_sweep(path)
    assert caught.value.problems == [
        f"{path}:7: experiment.max_iterations: must be a whole number from 1 to 10000, got 2.5",
        f"{path}:8: experiment.tolerance: must be a number in (0, 1), got 'x'",
        f"{path}:9: experiment.min_step: must be a positive number of seconds, got inf"]


def test_a_sweeps_call_timeout_is_checked_and_reaches_the_instances(c_fmus, tmp_path):
    sweep = load_sweep(sweep_file(tmp_path, c_fmus, "call_timeout = 5"))
    assert sweep.scenario.experiment.call_timeout == 5
    assert all(c.model.call_timeout == 5 for c in sweep.scenario.components.values())
    path = sweep_file(tmp_path, c_fmus, "call_timeout = -1")
    with pytest.raises(ScenarioError) as caught:
        load_sweep(path)
    assert caught.value.problems == [
        f"{path}:7: experiment.call_timeout: must be a finite number of seconds > 0, got -1"]
