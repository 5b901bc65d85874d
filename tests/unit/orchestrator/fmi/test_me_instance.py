"""Me2Instance and Me3Instance on the Reference FMUs, driven as the master drives an instance: a
step from an FMU state and its retry after set_state give the same bits, and so does a serialized
state restored in a fresh instance (time events included); a time event inside a step is handled
at its time; the FMU ending the run is a Discard at that time; restart gives a fresh instance's
rows; discrete inputs are set in an event where they change; failures name the call."""

from __future__ import annotations

import ctypes
import dataclasses

import numpy as np
import pytest

from orchestrator.fmi import new_instance
from orchestrator.fmi.buffers import TypedBuffer
from orchestrator.fmi.me_instance import Me2Instance, Me3Instance
from orchestrator.fmi.model_description import read_model_info
from orchestrator.fmi.model_description3 import read_model_info3
from orchestrator.fmi.status import Status
from tests.fixtures.paths import SHARED

pytestmark = pytest.mark.skipif(not (SHARED / "reference-fmus-3").is_dir(), reason=f"no Reference FMUs in {SHARED}")


def me_model(name: str, version: int = 2, **changes):
    path = SHARED / f"reference-fmus-{version}" / f"{name}.fmu"
    model = (read_model_info3 if version == 3 else read_model_info)(path).as_model_exchange()
    return dataclasses.replace(model, **changes)


def started(model, start: float = 0.0, stop: float = 10.0):
    instance = new_instance("m", model)
    instance.open(start, stop)
    instance.enter_initialization_mode()
    instance.exit_initialization_mode()
    return instance


class Driver:
    """Steps an instance on a grid and reads its Real (or Integer) outputs after every step."""

    def __init__(self, instance, names: list[str], kind: str = "Real"):
        self.instance, self.step = instance, instance.stepper()
        self.buffer = TypedBuffer(kind, len(names))
        self.read = instance.reader(kind, names, self.buffer.values)

    def run(self, t: float, h: float, n: int) -> list[tuple[float, ...]]:
        rows = []
        for k in range(n):
            start = t + k * h
            assert self.step(start, t + (k + 1) * h - start, True) <= Status.WARNING, self.instance.messages
            assert self.read() == Status.OK
            rows.append(tuple(self.buffer.values))
        return rows


@pytest.mark.parametrize("name, version, outputs", [("BouncingBall", 2, ["h", "v"]), ("VanDerPol", 3, ["x0", "x1"])])
def test_a_step_from_a_state_and_its_retry_after_set_state_are_the_same_bits(name, version, outputs):
    runs = []
    for _ in range(2):  # and a second instance through the same calls: the same bits again
        with started(me_model(name, version)) as instance:
            driver = Driver(instance, outputs)
            driver.run(0.0, 0.01, 37)  # CVode goes on across these points
            state = instance.get_state()
            first = driver.run(0.37, 0.01, 60)  # through a bounce
            instance.set_state(state)
            assert driver.run(0.37, 0.01, 60) == first
            instance.free_state(state)
            runs.append(first)
    assert runs[0] == runs[1]


@pytest.mark.parametrize("name, version, outputs, kind", [("BouncingBall", 2, ["h", "v"], "Real"),
                                                          ("Stair", 3, ["counter"], "Integer")])
def test_a_serialized_state_goes_on_in_a_fresh_instance_bit_for_bit(name, version, outputs, kind):
    with started(me_model(name, version)) as instance:
        driver = Driver(instance, outputs, kind)
        driver.run(0.0, 0.1, 25)
        data = instance.serialized_state()
        expected = driver.run(2.5, 0.1, 40)
    with started(me_model(name, version)) as fresh:
        fresh.restore_serialized_state(data)
        assert Driver(fresh, outputs, kind).run(2.5, 0.1, 40) == expected
    if name == "Stair":  # its time events came through: the counter went on counting
        assert [row[0] for row in expected[::10]] == [3, 4, 5, 6]
    with started(me_model(name, version)) as other, pytest.raises(Exception, match="not a state"):
        other.restore_serialized_state(data[:-1])


def test_a_time_event_inside_a_step_is_handled_at_its_time():
    with started(me_model("Stair")) as instance:
        calls, times, events = instance._calls, [0.0], []
        set_time, event_mode = calls.set_time, calls.event_mode
        calls.set_time = lambda c, t: times.append(t) or set_time(c, t)
        calls.event_mode = lambda c: events.append(times[-1]) or event_mode(c)
        counters = [row[0] for row in Driver(instance, ["counter"], "Integer").run(0.0, 0.3, 10)]
    assert events == [1.0, 2.0, 3.0]  # exactly, between the points 0.9 and 1.2 (3.0 is one: the step's end)
    assert counters == [1, 1, 1, 2, 2, 2, 3, 3, 3, 4]  # t = 0.3 ... 3.0: the step that ends at 3 s has its event


def test_the_fmu_ending_the_run_is_a_discard_at_its_time():
    with started(me_model("Stair", 2)) as instance:
        step = instance.stepper()
        statuses = [step(k * 0.5, 0.5, True) for k in range(18)]
        assert statuses[:17] == [Status.OK] * 17 and statuses[17] == Status.DISCARD
        assert instance.terminated_at() == 9.0 and instance.step_function == "fmi2NewDiscreteStates"


@pytest.mark.parametrize("version", [2, 3])
def test_restart_gives_a_fresh_instances_rows(version):
    model = me_model("VanDerPol", version)
    with started(model, 0.0, 20.0) as instance:
        Driver(instance, ["x0", "x1"]).run(0.0, 0.05, 100)
        instance.finish_run()
        assert instance.restart(0.0, 5.0, 1e-7)
        instance.set_values({"mu": 2.0})
        instance.enter_initialization_mode()
        instance.exit_initialization_mode()
        restarted = Driver(instance, ["x0", "x1"]).run(0.0, 0.05, 100)
    fresh = new_instance("m", dataclasses.replace(model, setup_tolerance=1e-7))
    with fresh:
        fresh.open(0.0, 5.0)
        fresh.set_values({"mu": 2.0})
        fresh.enter_initialization_mode()
        fresh.exit_initialization_mode()
        assert Driver(fresh, ["x0", "x1"]).run(0.0, 0.05, 100) == restarted


def test_an_indicator_whose_sign_changed_between_steps_is_an_event_at_the_steps_start():
    """As a held input that jumps at a communication point would flip it: here the record of the
    last step's end says the ball was below the floor."""
    with started(me_model("BouncingBall")) as instance:
        driver, log = Driver(instance, ["h", "v"]), []
        driver.run(0.0, 0.1, 2)
        calls = instance._calls
        set_time, event_mode = calls.set_time, calls.event_mode
        calls.set_time = lambda c, t: log.append(t) or set_time(c, t)
        calls.event_mode = lambda c: log.append("event") or event_mode(c)
        instance._book.indicators = (-1.0,)
        driver.run(0.2, 0.1, 1)
    assert log.count("event") == 1 and log[:2] == [0.2, "event"]  # at the step's start, before integrating


def test_discrete_inputs_are_set_in_an_event_where_they_change():
    with started(me_model("Feedthrough")) as instance:
        calls, events = instance._calls, []
        event_mode = calls.event_mode
        calls.event_mode = lambda c: events.append(c) or event_mode(c)
        value, out = (ctypes.c_int * 1)(7), TypedBuffer("Integer", 1)
        write, read = instance.writer("Integer", ["Int32_input"], value), instance.reader("Integer", ["Int32_output"],
                                                                                          out.values)
        assert write() == Status.OK and read() == Status.OK and out.values[0] == 7 and len(events) == 1
        assert write() == Status.OK and len(events) == 1  # unchanged: no event
        assert instance.stepper()(0.0, 0.1, True) == Status.OK
        value[0] = -3
        assert write() == Status.OK and read() == Status.OK and out.values[0] == -3 and len(events) == 2


def test_a_failed_evaluation_and_a_failed_cvode_name_what_failed():
    with started(me_model("VanDerPol")) as instance:
        instance._calls.derivatives = lambda c, dx, n: Status.ERROR
        assert instance.stepper()(0.0, 0.1, True) == Status.ERROR
        assert instance.step_function == "fmi2GetDerivatives"
    with started(me_model("VanDerPol", 3, setup_tolerance=1e-300)) as instance:
        assert instance.stepper()(0.0, 0.1, True) == Status.ERROR and instance.step_function == "CVode"
        error = instance.failure(instance.step_function, Status.ERROR, 0.0)
        assert error.function == "CVode" and "CVode failed at t = 0.0 s (CV_TOO_MUCH_ACC)" in error.detail


def counted(call, calls: list):
    def counting(*args):
        calls.append(args)
        return call(*args)

    return counting


def test_an_fmu_that_needs_no_completed_step_gets_none_and_the_same_bits():
    model = me_model("BouncingBall")
    quiet = dataclasses.replace(model, me=dataclasses.replace(model.me, needs_completed_integrator_step=False))
    rows = []
    for each in (model, quiet):
        with started(each) as instance:
            completed: list[float] = []
            instance._calls.completed = counted(instance._calls.completed, completed)
            rows.append(Driver(instance, ["h", "v"]).run(0.0, 0.1, 30))
            assert bool(completed) == (each is model)
    # the same integrator steps; the points between them interpolated by one route or the other
    assert np.allclose(rows[0], rows[1], rtol=0, atol=1e-10)


def test_the_instance_is_of_the_fmus_version_and_refuses_a_step_before_initialization():
    assert isinstance(new_instance("a", me_model("Dahlquist", 2)), Me2Instance)
    with new_instance("b", me_model("Dahlquist", 3)) as instance:
        assert isinstance(instance, Me3Instance)
        instance.open(0.0, 1.0)
        assert instance.stepper()(0.0, 0.1, True) == Status.ERROR
        assert "not initialized" in instance.messages[-1][1]
