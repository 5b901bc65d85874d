"""The master: closed forms with the orchestrator's test blocks, failure paths, and whole scenarios
held against a monolithic solve_ivp and against the paper (Fig. 2, Fig. 7)."""

from __future__ import annotations

import dataclasses
import math
import tempfile
from pathlib import Path

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from antiresonance.blocks.chain_dynamics import LinkChain
from orchestrator.errors import ScenarioError
from orchestrator.loading import load_scenario, parse_scenario
from orchestrator.master import run
from orchestrator.model import Experiment
from orchestrator.model.graph import stepping_order
from orchestrator.results import read_csv
from tests.fixtures.paths import SCENARIOS
from tests.fixtures.test_fmus import build_test_fmus, oscillator_scenario


@pytest.fixture(scope="session")
def test_fmus() -> dict[str, Path]:
    return build_test_fmus()


def oscillator(test_fmus, algorithm: str, step: float = 0.01, stop: float = 1.0) -> str:
    return oscillator_scenario(test_fmus["OrchTestIntegrator"], algorithm, step, stop)


def probe(test_fmus, parameters: str = "", start: float = 0.0, stop: float = 2.0, step: float = 1e-3,
          record: str = "") -> str:
    return f"""[components.probe]
fmu = "{test_fmus["OrchTestProbe"]}"
parameters = {{ {parameters} }}
[experiment]
start = {start}
stop = {stop}
step = {step}
{record}
"""


def scenario_of(text: str, name: str = "test.toml"):
    return parse_scenario(text, Path(tempfile.gettempdir()) / name)


@pytest.mark.parametrize("algorithm", ["gauss-seidel", "jacobi"])
def test_both_algorithms_follow_their_discrete_closed_form(test_fmus, algorithm):
    h, n = 0.01, 100
    result = run(scenario_of(oscillator(test_fmus, algorithm, h, n * h)))
    # Jacobi is explicit Euler of the pair; Gauss-Seidel (a first) feeds b the new a: symplectic Euler
    if algorithm == "jacobi":
        update = np.array([[1.0, h], [-h, 1.0]])
    else:
        update = np.array([[1.0, 0.0], [-h, 1.0]]) @ np.array([[1.0, h], [0.0, 1.0]])
    expected = np.array([np.linalg.matrix_power(update, k) @ [1.0, 0.0] for k in range(n + 1)])
    np.testing.assert_allclose(result["a.y"], expected[:, 0], rtol=0, atol=1e-12)
    np.testing.assert_allclose(result["b.y"], expected[:, 1], rtol=0, atol=1e-12)
    assert result.stopped is None


def test_time_grid_is_t0_plus_k_h_and_row_0_is_the_initial_state(test_fmus):
    result = run(scenario_of(probe(test_fmus, start=0.3, stop=1.3, step=0.1)))
    assert len(result) == 11
    assert [float(t) for t in result.time] == [0.3 + k * 0.1 for k in range(11)]
    assert result["probe.y"][0] == 0.0  # before any step
    np.testing.assert_allclose(result["probe.y"][1:], result.time[1:], rtol=1e-14)  # y = end time of the step


def test_record_interval_keeps_every_nth_step(test_fmus):
    result = run(scenario_of(probe(test_fmus, stop=1.0, step=0.01, record="[record]\ninterval = 0.05")))
    assert len(result) == 21
    np.testing.assert_allclose(result.time, np.arange(21) * 0.05, rtol=0, atol=1e-15)
    np.testing.assert_allclose(result["probe.y"][1:], result.time[1:], rtol=1e-13)


def test_boolean_integer_and_input_start_values_use_their_setters(test_fmus):
    scenario = scenario_of(probe(test_fmus, "negate = true, count = 3, u = 0.5", stop=1.0, step=0.25))
    assert scenario.warnings == ()  # u is given a value: not a forgotten connection
    result = run(scenario)
    np.testing.assert_allclose(result["probe.y"][1:], -3 * result.time[1:] + 0.5, rtol=1e-14)


def test_discard_at_one_second_keeps_every_row_up_to_it(test_fmus):
    result = run(scenario_of(probe(test_fmus, "discard_time = 1.0")))
    stop = result.stopped
    assert stop is not None
    assert "probe: fmi2DoStep returned fmi2Discard" in str(stop) and "t = 1 s" in str(stop)
    assert (stop.instance, stop.status) == ("probe", "fmi2Discard") and stop.time == pytest.approx(1.0)
    assert len(result) == 1001 and result.time[-1] == pytest.approx(1.0)


def test_non_finite_output_stops_the_run_naming_the_variable(test_fmus):
    result = run(scenario_of(probe(test_fmus, "nan_time = 0.5")))
    assert result.stopped is not None and "probe.y = nan (non-finite output)" in str(result.stopped)
    assert result.stopped.variable == "y" and result.stopped.time == pytest.approx(0.5)
    assert result.time[-1] == pytest.approx(0.499) and np.isfinite(result["probe.y"]).all()


def test_exception_inside_an_fmu_is_a_fatal_stop_and_the_process_goes_on(test_fmus):
    result = run(scenario_of(probe(test_fmus, "raise_time = 0.2")))
    assert result.stopped is not None and "fmi2Fatal" in str(result.stopped)
    assert result.time[-1] == pytest.approx(0.2)
    assert run(scenario_of(probe(test_fmus, stop=0.1))).stopped is None


def test_instances_and_unzip_folders_are_released_also_after_a_failure(test_fmus):
    def leftovers():
        return sorted(Path(tempfile.gettempdir()).glob("fmu-probe-*"))

    before = leftovers()
    run(scenario_of(probe(test_fmus, "discard_time = 0.1", stop=0.2)))
    run(scenario_of(probe(test_fmus, stop=0.2)))
    assert leftovers() == before


def test_result_csv_is_written_atomically_and_reads_back(test_fmus, tmp_path):
    result = run(scenario_of(oscillator(test_fmus, "jacobi")))
    path = result.to_csv(tmp_path / "out" / "result.csv")
    assert [p.name for p in path.parent.iterdir()] == ["result.csv"]  # no temporary file left
    back = read_csv(path)
    assert back.columns == ["time", "a.y", "b.y"]
    np.testing.assert_array_equal(back.data, result.data)  # %.17g round-trips doubles exactly


def test_with_overrides_revalidates(test_fmus):
    scenario = scenario_of(oscillator(test_fmus, "gauss-seidel"))
    faster = scenario.with_overrides({"a.k": 2.0})
    assert faster.components["a"].parameters == {"y_start": 1.0, "k": 2.0}
    with pytest.raises(ScenarioError, match=r"--set a\.kk: a has no parameter or input 'kk' \(did you mean a\.k\?\)"):
        scenario.with_overrides({"a.kk": 2.0})


def test_gauss_seidel_order_follows_the_connections_not_the_declaration():
    fig2 = load_scenario(SCENARIOS / "fig2_sine_2hz.toml")
    assert stepping_order(list(fig2.components)[::-1], fig2.connections) == ["source", "plant"]
    loop = load_scenario(SCENARIOS / "rio_negative_lag.toml")
    assert stepping_order(list(loop.components), loop.connections) == ["rio", "plant", "lag"]  # loop: first declared


# ---- whole scenarios with the project's FMUs ------------------------------------------------------
def shorter(scenario, stop: float, step: float, algorithm: str, interval: float | None = None):
    return dataclasses.replace(scenario, experiment=Experiment(0.0, stop, step, algorithm), record_interval=interval,
                               record=["plant.vx", "plant.phi1"])


@pytest.fixture(scope="module")
def monolithic_fig2_vx():
    """Mean v_x over the last 5 s of the same equations solved in one piece (rtol 1e-8)."""
    chain, omega = LinkChain(), 2 * math.pi * 2.0
    solution = solve_ivp(lambda t, x: chain.rhs(x, 3e-5 * math.sin(omega * t)), (0.0, 10.0), chain.rest_state(),
                         method="DOP853", rtol=1e-8, atol=1e-12, dense_output=True)
    return float(solution.sol(np.arange(5000, 10001) * 1e-3)[2 * chain.n].mean())


@pytest.mark.slow
@pytest.mark.parametrize("algorithm", ["gauss-seidel", "jacobi"])
def test_fig2_mean_speed_matches_monolithic_solve_ivp(built_fmus, monolithic_fig2_vx, algorithm):
    scenario = load_scenario(SCENARIOS / "fig2_sine_2hz.toml")
    scenario = dataclasses.replace(scenario, experiment=dataclasses.replace(scenario.experiment, algorithm=algorithm))
    result = run(scenario)
    assert result.stopped is None and len(result) == 10001
    vx = float(result["plant.vx"][result.time >= 5.0 - 1e-9].mean())
    assert -0.075 < monolithic_fig2_vx < -0.055  # the paper: about -0.065 m/s
    # the issue asks for 0.5 %; the input held over each 1 ms step leaves ~5e-6, so hold it to 1e-4
    assert vx == pytest.approx(monolithic_fig2_vx, rel=1e-4)


@pytest.mark.slow
def test_gauss_seidel_and_jacobi_differ_less_with_a_smaller_step(built_fmus):
    fig2 = load_scenario(SCENARIOS / "fig2_sine_2hz.toml")
    differences = []
    for step in (4e-3, 2e-3, 1e-3):
        gs, jacobi = (run(shorter(fig2, 2.0, step, algorithm, interval=4e-3))
                      for algorithm in ("gauss-seidel", "jacobi"))
        differences.append(float(np.abs(gs["plant.phi1"] - jacobi["plant.phi1"]).max()))
    assert differences[0] > 0
    # a one-step delay of the input: the difference is first order in the step
    assert differences[0] / differences[1] == pytest.approx(2.0, rel=0.05)
    assert differences[1] / differences[2] == pytest.approx(2.0, rel=0.05)


def frequency_hz(time: np.ndarray, signal: np.ndarray) -> float:
    """From upward zero crossings, located by linear interpolation."""
    i = np.flatnonzero((signal[:-1] < 0) & (signal[1:] >= 0))
    crossings = time[i] - signal[i] * (time[i + 1] - time[i]) / (signal[i + 1] - signal[i])
    return (len(crossings) - 1) / (crossings[-1] - crossings[0])


@pytest.mark.slow
def test_rio_negative_feedback_through_the_lag_entrains_near_the_anti_resonance(built_fmus):
    scenario = load_scenario(SCENARIOS / "rio_negative_lag.toml")
    result = run(scenario)
    last = result.time >= 30.0 - 1e-9
    assert result.stopped is None
    assert 2.6 <= frequency_hz(result.time[last], result["plant.phi1"][last]) <= 3.5
    assert np.abs(result["plant.vx"][last]).mean() > 0.06

    # the same loop without the filter: plant.phi1 straight into the RIO
    text = scenario.path.read_text().replace('"plant.phi1 -> lag.u",', "")
    text = text.replace('"lag.y -> rio.u",', '"plant.phi1 -> rio.u",')
    text = text[: text.index("[components.lag]")] + text[text.index("[experiment]"):]
    text = text.replace(', "lag.y"', "")
    direct = run(parse_scenario(text, scenario.path))
    assert direct.stopped is None
    assert 5.4 <= frequency_hz(direct.time[last], direct["plant.phi1"][last]) <= 6.0
