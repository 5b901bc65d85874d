"""Sweeps with a [branch] time: the prefix runs once, every variant continues from its snapshot,
and each row equals a fresh full run that sets the variant's values at the branch time."""

from __future__ import annotations

import pytest

from orchestrator.errors import ScenarioError
from orchestrator.loading import load_sweep
from orchestrator.master import run
from orchestrator.master.branch import Branch
from orchestrator.sweep import run_sweep
from orchestrator.sweep.variant import evaluate_metrics
from tests.fixtures.c_fmus.scenarios import scenario_text
from tests.fixtures.paths import ROOT

SWEEP = """scenario = "{scenario}"
[vary]
"ball.e" = [0.3, 0.6, 0.9]
[branch]
time = {time}
[metrics]
h = {{ kind = "mean", signal = "ball.h", window = 1.0, frequency = 1.0 }}
y = {{ kind = "mean", signal = "lin.y", window = 1.0, frequency = 1.0 }}
"""


@pytest.fixture
def branched_sweep(c_fmus, tmp_path):
    components = {"ball": (c_fmus["BouncingBall"], {"h_start": 1.0}), "lin": (c_fmus["LinearSystem"], {"a": -3.0})}
    (tmp_path / "s.toml").write_text(scenario_text(components, ["ball.h -> lin.u"], stop=2.0, step=0.01))
    (tmp_path / "sweep.toml").write_text(SWEEP.format(scenario="s.toml", time=0.6))
    return load_sweep(tmp_path / "sweep.toml")


@pytest.mark.parametrize("workers", [1, 2])
def test_branched_rows_are_fresh_runs_changed_at_the_branch_time(branched_sweep, tmp_path, workers):
    sweep = branched_sweep
    assert sweep.branch_steps == 60
    summary = run_sweep(sweep, tmp_path / f"out{workers}", workers=workers, progress=False)
    assert not summary.failed and summary.computed == 3
    for variant, row in zip(sweep.variants, summary.rows, strict=True):
        fresh = run(sweep.scenario, branch=Branch(60, variant.overrides))  # all in one run, no snapshot
        expected = evaluate_metrics(fresh, sweep.metrics, dict(variant.values))["metrics"]
        assert expected == {"h": row["h"], "y": row["y"]}  # exactly
    assert len({row["h"] for row in summary.rows}) == 3  # e changed the bounces after 0.6 s
    assert len({row["y"] for row in summary.rows}) == 3


def test_a_branch_that_cannot_be_taken_is_refused_line_by_line(built_fmus, c_fmus, tmp_path):
    fig2 = ROOT / "scenarios" / "fig2_sine_2hz.toml"
    (tmp_path / "a.toml").write_text(SWEEP.replace('"ball.e"', '"source.f"')
                                     .format(scenario=fig2, time="2.0\nwhen = 1").replace("ball.h", "plant.vx")
                                     .replace("lin.y", "plant.phi1"))
    with pytest.raises(ScenarioError) as refused:
        load_sweep(tmp_path / "a.toml")
    text = "\n".join(refused.value.problems)
    assert "source.f (parameter, fixed) cannot change while the run steps" in text
    assert "branch.when: unknown key" in text
    components = {"ball": (c_fmus["BouncingBall"], {}), "lin": (c_fmus["LinearSystem"], {})}
    (tmp_path / "s.toml").write_text(scenario_text(components, ["ball.h -> lin.u"], stop=2.0, step=0.01))
    for time, message in (("0.605", "not on the step grid"), ("2.5", "is not inside the run"),
                          ('"soon"', "not a finite number")):
        (tmp_path / "b.toml").write_text(SWEEP.format(scenario="s.toml", time=time))
        with pytest.raises(ScenarioError, match=message):
            load_sweep(tmp_path / "b.toml")


@pytest.mark.filterwarnings("ignore:overflow encountered:RuntimeWarning")  # the master's finiteness check
def test_a_failed_prefix_fails_every_variant_with_its_reason(c_fmus, tmp_path):
    components = {"ball": (c_fmus["BouncingBall"], {}), "lin": (c_fmus["LinearSystem"], {"a": 3000.0, "x_start": 1.0})}
    (tmp_path / "s.toml").write_text(scenario_text(components, ["ball.h -> lin.u"], stop=2.0, step=0.01))
    (tmp_path / "sweep.toml").write_text(SWEEP.format(scenario="s.toml", time=0.6))
    summary = run_sweep(load_sweep(tmp_path / "sweep.toml"), tmp_path / "out", workers=1, progress=False)
    assert summary.computed == 3 and len(summary.failed) == 3  # x = exp(3000 t) overflows long before 0.6 s
    assert all(row["message"].startswith("the run before the branch time failed: ") and "lin.y" in row["message"]
               for row in summary.rows)
