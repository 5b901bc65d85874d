"""Input extrapolation from the FMU's own output derivatives (fmi2GetRealOutputDerivatives).

a = LinearSystem (x' = -x, x(0) = 1: y_a = e^-t, and it gives dy_a/dt = -y_a) feeds b = LinearSystem
(x' = -x + u, x(0) = 0), Jacobi with linear extrapolation. Both integrate exactly over a step for
an input polynomial, so the co-simulation is a recursion that the test computes on its own:
with the derivatives, b's input over [t_k, t_k + h] is y_a(t_k) (1 - s) (the Taylor line, from the
first step on); without them (the same FMU declaring maxOutputDerivativeOrder 0) it is the secant
through the last two samples, held on the first step. The exact solution is y_b = t e^-t.
"""

from __future__ import annotations

import math
import zipfile

import numpy as np
import pytest

from orchestrator.master import run
from tests.fixtures.c_fmus.scenarios import scenario

H, STOP = 0.1, 2.0


def without_derivatives(fmu, tmp_path):
    """The FMU, declaring maxOutputDerivativeOrder 0: the master must take finite differences."""
    copy = tmp_path / "LinearSystemNoDerivatives.fmu"
    with zipfile.ZipFile(fmu) as source, zipfile.ZipFile(copy, "w") as target:
        for info in source.infolist():
            data = source.read(info)
            if info.filename == "modelDescription.xml":
                data = data.replace(b'maxOutputDerivativeOrder="1"', b'maxOutputDerivativeOrder="0"')
            target.writestr(info, data)
    return copy


def expected_b(slopes) -> np.ndarray:
    """y_b at t_k for b's input u(t_k + s) = y_a(t_k) + slope_k s, integrated exactly."""
    decay = math.exp(-H)
    phi0, phi1 = 1.0 - decay, H - 1.0 + decay  # integrals over [0, h] of e^-(h-s) and e^-(h-s) s
    x, rows = 0.0, [0.0]
    for k, slope in enumerate(slopes):
        x = decay * x + math.exp(-k * H) * phi0 + slope * phi1
        rows.append(x)
    return np.array(rows)


def chain(tmp_path, source_fmu, target_fmu, **settings):
    components = {"a": (source_fmu, {"x_start": 1.0, "u": 0.0}), "b": (target_fmu, {})}
    return run(scenario(tmp_path, components, ["a.y -> b.u"], stop=STOP, step=H,
                        settings={"algorithm": "jacobi", "extrapolation": 1, **settings}))


def test_linear_extrapolation_takes_the_fmus_derivative_and_is_exact_from_the_first_step(c_fmus, tmp_path):
    steps = round(STOP / H)
    y_a = np.exp(-H * np.arange(steps + 1))
    with_rates = chain(tmp_path, c_fmus["LinearSystem"], c_fmus["LinearSystem"])
    np.testing.assert_allclose(with_rates["b.y"], expected_b(-y_a[:-1]), rtol=0, atol=1e-14)
    secants = [0.0] + [(y_a[k] - y_a[k - 1]) / H for k in range(1, steps)]
    plain = chain(tmp_path, without_derivatives(c_fmus["LinearSystem"], tmp_path), c_fmus["LinearSystem"])
    np.testing.assert_allclose(plain["b.y"], expected_b(secants), rtol=0, atol=1e-14)
    exact = with_rates.time * np.exp(-with_rates.time)
    error, error_plain = (np.max(np.abs(r["b.y"] - exact)) for r in (with_rates, plain))
    assert error < 0.2 * error_plain  # measured 6.4e-4 against 4.7e-3


def test_derivatives_of_a_lower_order_than_the_extrapolation_are_not_used(c_fmus, tmp_path):
    """Quadratic extrapolation from an FMU that gives the first derivative only: a Taylor line
    would cost the order, so the samples are the FMU's outputs, bit for bit as without them."""
    plain_fmu = without_derivatives(c_fmus["LinearSystem"], tmp_path)
    given = chain(tmp_path, c_fmus["LinearSystem"], c_fmus["LinearSystem"], extrapolation=2)
    plain = chain(tmp_path, plain_fmu, c_fmus["LinearSystem"], extrapolation=2)
    assert np.array_equal(given.data, plain.data)


@pytest.mark.parametrize("algorithm", ["jacobi", "gauss-seidel"])
def test_step_control_with_derivatives_keeps_the_error_within_the_tolerance(c_fmus, tmp_path, algorithm):
    """Rolled-back steps restore the derivatives with the values (they share the exchange buffer)."""
    result = chain(tmp_path, c_fmus["LinearSystem"], c_fmus["LinearSystem"], tolerance=1e-6, algorithm=algorithm)
    exact = result.time * np.exp(-result.time)
    assert result.steps["rejected"] >= 0 and result.time[-1] == pytest.approx(STOP)
    assert np.max(np.abs(result["b.y"] - exact)) < 2e-5
