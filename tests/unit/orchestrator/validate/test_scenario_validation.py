"""Scenario loading and validation (no FMU is instantiated here)."""

from __future__ import annotations

import re
import zipfile
from pathlib import Path

import pytest

from orchestrator.errors import ScenarioError
from orchestrator.formats.overrides import parse_value as parse_cli_value
from orchestrator.loading import load_scenario, parse_scenario
from tests.fixtures.paths import ROOT
from tests.fixtures.test_fmus import build_test_fmus, two_blocks

BROKEN = ROOT / "tests" / "fixtures" / "broken"


@pytest.fixture(scope="session")
def test_fmus() -> dict[str, Path]:
    return build_test_fmus()



def problems_of(text: str, path: Path, overrides=None) -> list[str]:
    with pytest.raises(ScenarioError) as caught:
        parse_scenario(text, path, overrides)
    return caught.value.problems


def test_the_two_paper_scenarios_load_with_their_values(built_fmus):
    fig2 = load_scenario(ROOT / "scenarios" / "fig2_sine_2hz.toml")
    assert fig2.components["source"].parameters == {"amplitude": 3e-5, "f": 2.0}
    assert fig2.components["plant"].fmu == (ROOT / "fmus" / "Swimmer.fmu").resolve()
    assert (fig2.experiment.start, fig2.experiment.stop, fig2.experiment.step) == (0.0, 10.0, 1e-3)
    assert fig2.experiment.n_steps == 10_000 and fig2.warnings == ()
    assert fig2.record is None and "plant.vx" in fig2.recorded_variables()
    rio = load_scenario(ROOT / "scenarios" / "rio_negative_lag.toml")
    assert [str(c) for c in rio.connections] == ["rio.y -> plant.u", "plant.phi1 -> lag.u", "lag.y -> rio.u"]
    assert rio.components["lag"].parameters == {"k": 2**0.5, "T": 1 / (7 * 3.141592653589793)}
    assert rio.components["rio"].parameters == {"h": -1e3, "f_o": 0.1}


def test_every_problem_is_reported_at_once_in_line_order(built_fmus):
    with pytest.raises(ScenarioError) as caught:
        load_scenario(BROKEN / "many_problems.toml")
    where = str(BROKEN / "many_problems.toml")
    assert caught.value.problems == [
        f"{where}:2: connections: \"sorce.y -> plant.u\": no component 'sorce' (did you mean source?)",
        f"{where}:6: components.source.parameters.f: source.f (Real) must be a number, got 'fast'",
        f"{where}:12: experiment.strat: unknown key (did you mean start?)",
        f"{where}:14: experiment.step: step = 0 s must be > 0",
    ]


def test_lines_are_found_in_sub_tables_and_dotted_keys(built_fmus, tmp_path):
    text = f"""connections = ["source.y -> plant.u"]
[components.source]
fmu = "{ROOT / 'fmus' / 'Sine.fmu'}"
parameters.f = "x"
[components.plant]
fmu = "{ROOT / 'fmus' / 'Swimmer.fmu'}"
[components.plant.parameters]
m1 = 6e-4
water = "no"
[experiment]
stop = 1.0
step = 0.5
"""
    assert problems_of(text, tmp_path / "s.toml") == [
        f"{tmp_path / 's.toml'}:4: components.source.parameters.f: source.f (Real) must be a number, got 'x'",
        f"{tmp_path / 's.toml'}:9: components.plant.parameters.water: plant.water (Boolean) must be true or false, "
        "got 'no'",
    ]


def test_direct_feedthrough_loop_without_fmu_state_is_refused_with_the_cycle_named(test_fmus, tmp_path):
    probe = test_fmus["OrchTestProbe"]  # y depends directly on u; no canGetAndSetFMUstate
    text = two_blocks(probe, probe, '"a.y -> b.u", "b.y -> a.u"')
    assert problems_of(text, tmp_path / "loop.toml") == [
        f"{tmp_path / 'loop.toml'}:1: connections: direct-feedthrough loop a.y -> b.u -> b.y -> a.u -> a.y "
        "cannot be solved: iterating a step needs the FMU state, and a, b cannot get and set it "
        "(canGetAndSetFMUstate)"]
    # an integrator (output from its state) anywhere in the loop breaks it
    mixed = two_blocks(probe, test_fmus["OrchTestIntegrator"], '"a.y -> b.u", "b.y -> a.u"')
    assert parse_scenario(mixed, tmp_path / "ok.toml").connections


def test_not_co_simulation_and_not_an_fmu(test_fmus, tmp_path):
    empty = tmp_path / "Empty.fmu"
    with zipfile.ZipFile(empty, "w") as archive:
        archive.writestr("resources/readme.txt", "no model description")
    text = two_blocks(test_fmus["ModelExchangeOnly"], empty, "").replace(
        '[components.b]', 'kind = "co-simulation"\n[components.b]')
    where = tmp_path / "s.toml"
    assert problems_of(text, where) == [
        f"{where}:4: components.a.kind: {test_fmus['ModelExchangeOnly']}: no <CoSimulation> element "
        '(kind = "model-exchange" runs its Model Exchange interface)',
        f"{where}:6: components.b.fmu: {empty}: not an FMU (no modelDescription.xml in the archive)",
    ]
    probe = test_fmus["OrchTestProbe"]
    for kind, problem in (("model-exchange", "no <ModelExchange> element: it runs as Co-Simulation only"),
                          ("cs", "kind 'cs' is none of 'co-simulation', 'model-exchange'")):
        text = two_blocks(probe, probe, "").replace("[components.b]", f'kind = "{kind}"\n[components.b]')
        assert problems_of(text, where) == [f"{where}:4: components.a.kind: {probe}: {problem}"]


def test_unconnected_input_is_a_warning_with_its_start_value(test_fmus, tmp_path):
    text = two_blocks(test_fmus["OrchTestIntegrator"], test_fmus["OrchTestIntegrator"], '"a.y -> b.u"')
    scenario = parse_scenario(text, tmp_path / "s.toml")
    assert scenario.warnings == (f"{tmp_path / 's.toml'}:2: components.a: input a.u is not connected; "
                                 "its start value 0 is used (give it a value to say so)",)


def test_values_are_typed_for_their_setter(built_fmus):
    fig2 = load_scenario(ROOT / "scenarios" / "fig2_sine_2hz.toml", {"plant.water": False, "source.f": 3})
    assert fig2.components["plant"].parameters == {"water": False}
    assert fig2.components["source"].parameters["f"] == 3.0 and isinstance(fig2.components["source"].parameters["f"],
                                                                           float)
    with pytest.raises(ScenarioError, match=r"--set source\.f: source\.f \(Real\) must be a number, got True"):
        fig2.with_overrides({"source.f": True})
    assert fig2.with_overrides({"plant.vx": 0.0}).components["plant"].parameters["vx"] == 0.0  # initial="exact"
    with pytest.raises(ScenarioError, match=r"--set sorce\.f: no component 'sorce' \(did you mean source\?\)"):
        fig2.with_overrides({"sorce.f": 1.0})


def test_cli_values_are_toml_literals():
    assert parse_cli_value("6e-4") == 6e-4 and parse_cli_value("3") == 3
    assert parse_cli_value("false") is False and parse_cli_value("nan") != parse_cli_value("nan")
    assert parse_cli_value("fast") == "fast"


@pytest.mark.parametrize(("extra", "message"), [
    ("[record]\ninterval = 0.15", r":10: record\.interval: 0\.15 s must be a whole multiple of the step \(0\.1 s\)"),
    ('[record]\nvariables = ["a.yy"]', r":10: record\.variables: a has no variable 'yy' \(did you mean a\.y\?\)"),
    ("[record]\nvariables = [\"a.y\"]\nevery = 2", r":11: record\.every: unknown key"),
])
def test_record_table_is_checked(test_fmus, tmp_path, extra, message):
    text = two_blocks(test_fmus["OrchTestIntegrator"], test_fmus["OrchTestIntegrator"], '"a.y -> b.u"', extra)
    (problem,) = problems_of(text, tmp_path / "s.toml")
    assert re.search(message, problem), problem


def test_run_length_must_be_a_whole_number_of_steps(test_fmus, tmp_path):
    text = two_blocks(test_fmus["OrchTestIntegrator"], test_fmus["OrchTestIntegrator"], "").replace(
        "step = 0.1", "step = 0.3")
    (problem,) = problems_of(text, tmp_path / "s.toml")
    assert problem.endswith(":8: experiment.step: stop - start = 1 s is not a whole number of steps of 0.3 s "
                            "(did you mean step = 0.333333?)")


def test_unreadable_scenario_file_and_toml_syntax(tmp_path):
    with pytest.raises(ScenarioError, match=r"nope\.toml: cannot read the scenario file"):
        load_scenario(tmp_path / "nope.toml")
    with pytest.raises(ScenarioError, match=r"s\.toml:2: TOML syntax error: Invalid value \(at end of document\)"):
        parse_scenario('description = "x"\nconnections = [\n', tmp_path / "s.toml")

