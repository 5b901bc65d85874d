"""fmi.me_integrator and fmi.me_model without an FMU: a Python model behind ModelCalls2's interface
(every pointer an address, as CVode passes them) is integrated by Continuous. The inputs'
polynomial is set at every evaluation and at the segment's end; fmi2CompletedIntegratorStep comes
after every integrator step; roots are located; a failed FMI call and a failed CVode are named;
going on from a segment's end gives what one segment gives; what an instance knows round-trips
through its serialized form bit for bit."""

from __future__ import annotations

import ctypes
import math
from collections import deque

import numpy as np
import pytest

from orchestrator.fmi.me_integrator import Continuous, Reason
from orchestrator.fmi.me_model import Book, InputPolynomials, ModelCalls2, snapshot
from orchestrator.fmi.status import Status


def _values(address: int, n: int) -> np.ndarray:
    return np.ctypeslib.as_array((ctypes.c_double * n).from_address(address))


class FakeModel:
    """x' = f(t, x, u) with event indicators z(t, x); u the one Real input (value reference 0)."""

    component = 0
    NAMES = ModelCalls2.NAMES

    def __init__(self, f, x0, z=None, nominal=1.0):
        self.f, self.z, self.x, self.t, self.u = f, z, np.array(x0, float), 0.0, 0.0
        self.nominal, self.status = nominal, {}  # call -> the status it returns
        self.inputs: list[tuple[float, float]] = []  # (t, u) whenever u is set
        self.steps: list[float] = []  # the times of fmi2CompletedIntegratorStep

    def set_time(self, _c, t):
        self.t = t
        return self.status.get("time", 0)

    def set_states(self, _c, x, n):
        self.x[:] = _values(x, n)
        return 0

    def get_states(self, _c, x, n):
        _values(x, n)[:] = self.x
        return 0

    def nominals(self, _c, x, n):
        _values(x, n)[:] = self.nominal
        return 0

    def derivatives(self, _c, dx, n):
        _values(dx, n)[:] = self.f(self.t, self.x, self.u)
        return self.status.get("derivatives", 0)

    def indicators(self, _c, z, n):
        _values(z, n)[:] = self.z(self.t, self.x)
        return 0

    def completed(self, _no_set_prior):
        self.steps.append(self.t)
        return 0, False, False

    def real_setter(self, _references, values):
        def set_real():
            self.u = values[0]
            self.inputs.append((self.t, self.u))
            return 0

        return set_real


def continuous(model: FakeModel, nz: int = 0, reltol: float = 1e-10, needs_completed: bool = True,
               inputs: InputPolynomials | None = None) -> Continuous:
    inputs = inputs or InputPolynomials(model)  # type: ignore[arg-type]
    return Continuous(model, len(model.x), nz, reltol, 0.5, needs_completed, inputs, deque())  # type: ignore[arg-type]


def test_the_inputs_polynomial_is_set_at_every_evaluation_for_the_next_step_only():
    model = FakeModel(lambda t, x, u: [u], [0.0])
    inputs = InputPolynomials(model)  # type: ignore[arg-type]
    u0, rate, curvature = (ctypes.c_double * 1)(1.0), (ctypes.c_double * 1)(2.0), (ctypes.c_double * 1)(3.0)
    inputs.values[("u",)] = u0  # the value's writer, as the master calls it first
    writers = [inputs.derivative_writer(["u"], k, buffer, [0], [True]) for k, buffer in ((1, rate), (2, curvature))]
    solver = continuous(model, inputs=inputs)
    try:
        assert [write() for write in writers] == [0, 0]
        inputs.start(2.0)
        assert solver.integrate(2.0, 3.0, True) == (Reason.REACHED, 3.0)
        assert model.x[0] == pytest.approx(1 + 1 + 0.5, rel=1e-8)  # the integral of 1 + 2 s + 1.5 s^2 over [0, 1]
        assert model.inputs[-1] == (3.0, 4.5)  # u(t) at the end, where the master reads
        assert {round(u - (1 + 2 * (t - 2) + 1.5 * (t - 2) ** 2), 12) for t, u in model.inputs} == {0.0}
        inputs.stop()
        inputs.start(3.0)  # no derivatives written for this step: held, nothing set
        assert not inputs.active
        with pytest.raises(ValueError, match="order 3"):
            inputs.derivative_writer(["u"], 3, rate, [0], [True])
    finally:
        solver.free()


def test_completed_integrator_step_follows_every_integrator_step_unless_not_needed():
    model = FakeModel(lambda t, x, u: -x, [1.0])
    solver = continuous(model)
    try:
        assert solver.integrate(0.0, 2.0, True) == (Reason.REACHED, 2.0)
        assert len(model.steps) > 10 and model.steps == sorted(model.steps) and model.steps[-1] == 2.0
        assert model.x[0] == pytest.approx(math.exp(-2), rel=1e-8)
    finally:
        solver.free()
    quiet = FakeModel(lambda t, x, u: -x, [1.0])
    solver = continuous(quiet, needs_completed=False)
    try:
        assert solver.integrate(0.0, 2.0, True) == (Reason.REACHED, 2.0) and quiet.steps == []
        assert quiet.x[0] == model.x[0]  # the same integrator steps: CV_NORMAL with a stop time
    finally:
        solver.free()


def test_going_on_from_a_segments_end_is_one_segment_and_a_restart_costs_a_little():
    def run(points, resume):
        model = FakeModel(lambda t, x, u: [x[1], -x[0]], [1.0, 0.0])
        solver = continuous(model, reltol=1e-6)
        try:
            for t0, t1 in zip(points, points[1:]):
                assert solver.integrate(t0, t1, True, resume=resume and t0 > points[0])[0] == Reason.REACHED
            return model.x[0]
        finally:
            solver.free()

    points = list(np.linspace(0, 10, 101))
    whole, resumed, restarted = (abs(run(*how) - math.cos(10)) for how in (([0.0, 10.0], False), (points, True),
                                                                            (points, False)))
    assert resumed < 1.5 * whole < 1e-4  # CVode's history goes on: about the error of one segment
    assert restarted > 4 * resumed  # what the instance avoids where nothing changed


def test_a_root_of_the_event_indicators_ends_the_segment_there():
    model = FakeModel(lambda t, x, u: -x, [1.0], z=lambda t, x: [x[0] - 0.5])
    solver = continuous(model, nz=1)
    try:
        reason, t = solver.integrate(0.0, 2.0, True)
        assert reason == Reason.STATE_EVENT and t == pytest.approx(math.log(2), rel=1e-7)
        assert model.t == t and model.x[0] == pytest.approx(0.5, rel=1e-7)  # the FMU is there
        assert solver.indicators() and abs(solver.z[0]) < 1e-7
    finally:
        solver.free()


@pytest.mark.parametrize("status", [Status.DISCARD, Status.ERROR])
def test_a_failing_fmi_call_in_an_evaluation_is_named_with_its_status(status):
    model = FakeModel(lambda t, x, u: -x, [1.0])
    model.status["derivatives"] = status
    solver = continuous(model)
    try:
        assert solver.integrate(0.0, 1.0, True)[0] == Reason.FAILED
        assert solver.failure == ("fmi2GetDerivatives", status)
    finally:
        solver.free()


def test_a_failing_cvode_is_named_with_its_message():
    model = FakeModel(lambda t, x, u: x * x, [1.0])  # x = 1 / (1 - t): no solution beyond t = 1
    solver = continuous(model)
    try:
        reason, t = solver.integrate(0.0, 2.0, True)
        assert reason == Reason.FAILED and solver.failure == ("CVode", Status.ERROR) and 0.99 < t < 1.0
        level, text = solver.messages[-1]
        assert level == Status.ERROR and text.startswith("CVode failed at t = ") and "CV_" in text
    finally:
        solver.free()


def test_a_warning_is_remembered_and_the_segment_goes_on():
    model = FakeModel(lambda t, x, u: -x, [1.0])
    model.status["time"] = Status.WARNING
    solver = continuous(model)
    try:
        assert solver.integrate(0.0, 1.0, True) == (Reason.REACHED, 1.0) and solver.worst == Status.WARNING
    finally:
        solver.free()


def test_a_model_without_states_but_with_event_indicators_gets_a_dummy_state_for_their_roots():
    model = FakeModel(lambda t, x, u: [], [], z=lambda t, x: [t - 0.3])
    solver = continuous(model, nz=1)
    try:
        assert solver.solver is not None and solver.nx == 0
        reason, t = solver.integrate(0.0, 1.0, True)
        assert reason == Reason.STATE_EVENT and t == pytest.approx(0.3, abs=1e-12) and model.t == t
    finally:
        solver.free()


def test_a_model_without_states_or_indicators_has_no_solver():
    model = FakeModel(lambda t, x, u: [], [])
    solver = continuous(model)
    assert solver.solver is None
    assert solver.integrate(0.0, 1.5, True) == (Reason.REACHED, 1.5) and model.steps == [1.5]


def test_what_an_instance_knows_round_trips_through_a_serialized_state():
    book = Book(0.1 + 0.2, 1 / 3, (math.pi, -0.0, 1e-300), {"Integer\x1fn": b"\x01\x00\x00\x00"}, True, None)
    state, back = Book.unpack(b"fmu bytes" + book.pack())
    assert state == b"fmu bytes" and back == book
    assert back.indicators is not None and math.copysign(1, back.indicators[1]) == -1  # bits, not values
    with pytest.raises(ValueError, match="not a state"):
        Book.unpack(b"fmu bytes only, from a Co-Simulation instance")


def test_a_snapshot_sees_strings_by_their_contents():
    first, second = (ctypes.c_char_p * 2)(b"a", None), (ctypes.c_char_p * 2)(b"a", b"")
    assert snapshot("String", first) == snapshot("String", second)
    assert snapshot("Real", (ctypes.c_double * 2)(1.0, 2.0)) != snapshot("Real", (ctypes.c_double * 2)(1.0, 2.5))
