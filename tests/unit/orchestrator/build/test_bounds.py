"""Blocks declare physically meaningful bounds (`bounds = {name: (min, max)}`), written into the
FMU's modelDescription as FMI min/max; the validator then refuses values outside them."""

import pytest
from fmpy import read_model_description

from orchestrator.errors import ScenarioError
from orchestrator.loading import load_scenario
from tests.fixtures.paths import SCENARIOS


def test_declared_bounds_are_the_fmus_min_and_max(built_fmus):
    variables = {v.name: v for v in read_model_description(str(built_fmus["Rio"])).modelVariables}
    assert (variables["f_o"].min, variables["f_o"].max) == ("0.0", "1000.0")
    assert (variables["mu"].min, variables["mu"].max) == ("0.0", None)
    assert variables["g"].min is None  # not bounded: no attribute
    lag = {v.name: v for v in read_model_description(str(built_fmus["FirstOrder"])).modelVariables}
    assert lag["T"].min == "0.0"


@pytest.mark.parametrize("dotted, value, message", [
    ("rio.f_o", 2000.0, "rio.f_o (Real) = 2000.0 is above its max 1000.0 (modelDescription)"),
    ("rio.mu", -0.5, "rio.mu (Real) = -0.5 is below its min 0.0 (modelDescription)"),
    ("lag.T", -1.0, "lag.T (Real) = -1.0 is below its min 0.0 (modelDescription)"),
])
def test_values_outside_the_bounds_are_refused_before_the_run(built_fmus, dotted, value, message):
    with pytest.raises(ScenarioError) as caught:
        load_scenario(SCENARIOS / "rio_negative_lag.toml", {dotted: value})
    assert [p.split(": ", 2)[-1] for p in caught.value.problems] == [message]


def test_a_bound_on_a_variable_that_does_not_exist_fails_the_build(tmp_path):
    from orchestrator.build import FmuLibrary
    from orchestrator.errors import BuildError

    source = (SCENARIOS.parent / "blocks" / "FirstOrder.py").read_text()
    blocks = tmp_path / "blocks"
    blocks.mkdir()
    for name in ("lag_filter.py", "pythonfmu_block_support.py"):
        (blocks / name).write_text((SCENARIOS.parent / "blocks" / name).read_text())
    (blocks / "FirstOrder.py").write_text(source.replace('bounds = {"T": (0.0, None)}', 'bounds = {"TT": (0.0, None)}'))
    with pytest.raises(BuildError, match="bounds: 'TT' is not a Real variable of FirstOrder"):
        FmuLibrary("t", blocks, tmp_path / "fmus").build_all()


@pytest.mark.parametrize("block, mass", [("Swimmer", "m1"), ("Swimmer4", "m"), ("Swimmer5", "m")])
def test_the_swimmers_refuse_negative_masses_and_lengths_before_running(built_fmus, block, mass):
    variables = {v.name: v for v in read_model_description(str(built_fmus[block])).modelVariables}
    assert all(variables[name].min == "0.0" for name in (mass, "k", "ell", "d", "rho", "mu", "cT", "cN", "vn_bar"))
    with pytest.raises(ScenarioError, match=rf"plant\.{mass} \(Real\) = -0\.001 is below its min 0\.0"):
        _swimmer_scenario(built_fmus[block]).with_overrides({f"plant.{mass}": -1e-3})


def _swimmer_scenario(fmu):
    from orchestrator.loading import parse_scenario

    text = (SCENARIOS / "fig2_sine_2hz.toml").read_text().replace("@antiresonance/Swimmer.fmu", str(fmu))
    return parse_scenario(text, SCENARIOS / "fig2_sine_2hz.toml")
