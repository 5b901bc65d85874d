"""A Model Exchange plant in a closed loop with Co-Simulation controllers, against the loop's closed
form. The plant is the ME C fixture LinearSystemME (x' = a x + b u, a = -1, b = -1, x(0) = 1,
integrated by the master's CVode at 1e-12); the controller a first-order lag k/(1 + T s) (k = 1,
T = 0.5): either this project's FirstOrder FMU (pythonfmu, it holds its input over a step) or the
C fixture LinearSystem as that lag (x' = -2 x + 2 u, it takes the input polynomial). The loop is
(x, y)' = [[a, b], [k/T, -1/T]] (x, y), so expm gives it exactly.

The master feeds the ME plant the extrapolation's polynomial over each step (its inputs vary
continuously), so the coupling error is O(h^(p+1)) locally with extrapolation p: observed orders
1, 2, 3 with an interpolating controller. FirstOrder holds its input, so it gets the polynomial's
mean over the step: second order at most (orders 1, 2, 2). `orchestrator convergence` (Richardson
estimates, no closed form) observes the same orders.
"""

from __future__ import annotations

import csv

import numpy as np
import pytest
from scipy.linalg import expm

from orchestrator.cli import main
from orchestrator.loading import parse_scenario
from orchestrator.master import run

STEPS = (0.04, 0.02, 0.01, 0.005)
LOOP = np.array([[-1.0, -1.0], [2.0, -2.0]])
CONTROLLERS = {"FirstOrder": '[components.lag]\nfmu = "@antiresonance/FirstOrder.fmu"\n'
                             "parameters = {{ k = 1.0, T = 0.5, y_start = 0.0 }}\n",
               "LinearSystem": '[components.lag]\nfmu = "{cs}"\nparameters = {{ a = -2.0, b = 2.0, x_start = 0.0 }}\n'}
ORDERS = {"FirstOrder": (1, 2, 2), "LinearSystem": (1, 2, 3)}


def loop_text(c_fmus, controller: str, algorithm: str, extrapolation: int, step: float) -> str:
    return ('connections = ["plant.y -> lag.u", "lag.y -> plant.u"]\n'
            f'[components.plant]\nfmu = "{c_fmus["LinearSystemME"].as_posix()}"\ntolerance = 1e-12\n'
            "parameters = { a = -1.0, b = -1.0, x_start = 1.0 }\n"
            + CONTROLLERS[controller].format(cs=c_fmus["LinearSystem"].as_posix())
            + f'[experiment]\nstop = 2.0\nstep = {step}\nalgorithm = "{algorithm}"\nextrapolation = {extrapolation}\n')


def observed(errors: list[float]) -> np.ndarray:
    return np.log2(np.array(errors[:-1]) / np.array(errors[1:]))


@pytest.mark.parametrize("controller", list(CONTROLLERS))
@pytest.mark.parametrize("algorithm", ["jacobi", "gauss-seidel"])
def test_the_loop_converges_with_the_order_of_its_extrapolation(c_fmus, built_fmus, tmp_path, controller,
                                                                algorithm):
    for extrapolation, order in enumerate(ORDERS[controller]):
        errors = []
        for step in STEPS:
            text = loop_text(c_fmus, controller, algorithm, extrapolation, step)
            result = run(parse_scenario(text, tmp_path / "loop.toml"), estimate=False)
            assert result.stopped is None
            exact = np.array([expm(LOOP * t) @ [1.0, 0.0] for t in result.time])
            errors.append(float(np.max(np.abs(np.column_stack([result["plant.y"], result["lag.y"]]) - exact))))
        np.testing.assert_allclose(observed(errors), order, atol=0.2, err_msg=f"extrapolation {extrapolation}")
        assert errors[-1] < 0.5 ** extrapolation * 3e-3  # measured 2.0e-3, 2.6e-5, 3.1e-7 (LinearSystem)


@pytest.mark.slow
def test_orchestrator_convergence_observes_the_same_orders(c_fmus, tmp_path, capsys):
    for extrapolation, order in enumerate(ORDERS["LinearSystem"]):
        scenario = tmp_path / f"loop{extrapolation}.toml"
        scenario.write_text(loop_text(c_fmus, "LinearSystem", "jacobi", extrapolation, STEPS[0]))
        out = tmp_path / f"study{extrapolation}"
        assert main(["convergence", str(scenario), "--out", str(out), "--steps", ",".join(map(str, STEPS)),
                     "--signals", "plant.y", "--workers", "2"]) == 0
        with (out / "convergence.csv").open(newline="") as source:
            orders = [float(row["observed_order"]) for row in csv.DictReader(source) if row["observed_order"]]
        assert orders and np.allclose(orders, order, atol=0.3), (extrapolation, orders)
