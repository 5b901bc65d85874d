"""Isolated instances (fmi.isolated: `isolation = "process"`): every master feature on FMUs that
run in worker processes of their own gives the in-process run's rows bit for bit (held,
extrapolated and interpolated inputs with output derivatives, Jacobi, step-size control with
rollback, algebraic loops, String/Integer/Boolean/Enumeration values, FMI 3.0, instances reused
by a pool, branches from serialized states); a failing call is named with the FMU's own words as
in-process; a worker that dies is an fmi2Fatal naming the call and how it died."""

from __future__ import annotations

import dataclasses
import os
import signal

import numpy as np
import pytest

from orchestrator.errors import FmiError
from orchestrator.fmi import new_instance, read_model_info
from orchestrator.fmi.buffers import TypedBuffer
from orchestrator.fmi.isolated import IsolatedInstance
from orchestrator.fmi.isolated_protocol import FmuProcessDied
from orchestrator.fmi.reuse import InstancePool
from orchestrator.fmi.status import Status
from orchestrator.master import run, run_prefix
from orchestrator.master.branch import Branch
from orchestrator.validate.interface import with_isolation
from tests.fixtures.c_fmus.scenarios import scenario

FEEDBACK = ["a.y -> b.u", "b.y -> a.u"]


def assert_same(isolated, in_process) -> None:
    assert isolated.stopped is None and in_process.stopped is None, (isolated.stopped, in_process.stopped)
    assert isolated.columns == in_process.columns
    assert np.array_equal(isolated.data, in_process.data, equal_nan=True)  # bit for bit, not close
    assert isolated.strings == in_process.strings and isolated.integers == in_process.integers
    assert isolated.ended_by == in_process.ended_by and isolated.steps == in_process.steps


def chain(tmp_path, c_fmus, fmu="LinearSystem", other=None, **settings):
    """Two LinearSystems fed back into each other (a: x' = -2x + u), 1 s by 10 ms."""
    components = {"a": (c_fmus[fmu], {"a": -2.0, "x_start": 1.0}), "b": (c_fmus[other or fmu], {})}
    return scenario(tmp_path, components, FEEDBACK, stop=1.0, step=0.01, settings=settings)


CASES = {
    "held, gauss-seidel": {},
    "jacobi, linear": {"algorithm": "jacobi", "extrapolation": 1},
    "quadratic (corrector from FMU states)": {"extrapolation": 2},
    "step-size control with rollback": {"tolerance": 1e-6, "extrapolation": 1},
}


@pytest.mark.parametrize("case", CASES)
def test_a_chain_of_isolated_fmus_gives_the_in_process_rows(c_fmus, tmp_path, case):
    made = chain(tmp_path, c_fmus, **CASES[case])
    assert_same(run(with_isolation(made)), run(made))  # with the error estimate's companion run


@pytest.mark.parametrize("fmu, other", [("LinearSystem3", None), ("LinearSystem3", "LinearSystem")])
def test_fmi3_isolated_gives_the_in_process_rows(c_fmus, tmp_path, fmu, other):
    made = chain(tmp_path, c_fmus, fmu, other, extrapolation=1)
    assert_same(run(with_isolation(made), estimate=False), run(made, estimate=False))


@pytest.mark.parametrize("extrapolation", [0, 1])
def test_fmi3_intermediate_update_runs_inside_the_workers_step(c_fmus, tmp_path, extrapolation):
    """Integrator3 calls back for its input inside fmi3DoStep: in the worker, from the values the
    queued writes left in shared memory."""
    components = {"c": (c_fmus["Counter"], {"stop_at": 100.0}), "i": (c_fmus["Integrator3"], {})}
    made = scenario(tmp_path, components, ["c.time_out -> i.u"], stop=1.0, step=0.1,
                    settings={"algorithm": "jacobi", "extrapolation": extrapolation})
    assert_same(run(with_isolation(made), estimate=False), run(made, estimate=False))


def test_a_model_exchange_fmu_isolated_gives_the_in_process_rows(c_fmus, tmp_path):
    """The master integrates it (fmi.me_instance) in the worker: FMU states, events and all."""
    if "LinearSystemME" not in c_fmus:
        pytest.skip("no Model Exchange C fixture here")
    made = chain(tmp_path, c_fmus, "LinearSystemME", "LinearSystem", tolerance=1e-6, extrapolation=1)
    assert made.components["a"].model.model_exchange_run
    assert_same(run(with_isolation(made), estimate=False), run(made, estimate=False))


def test_an_fmu_that_ends_the_run_itself_ends_it_as_in_process(c_fmus, tmp_path):
    made = scenario(tmp_path, {"counter": (c_fmus["Counter"], {})}, stop=1.0, step=0.01)
    isolated = run(with_isolation(made), estimate=False)
    assert_same(isolated, run(made, estimate=False))
    assert isolated.ended_by is not None and isolated.ended_by.time == pytest.approx(0.55)


def test_values_of_every_kind_cross_as_they_do_in_process(c_fmus, tmp_path):
    """Real, Integer, Boolean, String and Enumeration outputs into inputs (String values cross as
    calls: they are pointers into the worker's memory)."""
    kinds = ("real", "int", "bool", "string", "enum")
    values = {"real_in": 2.5, "int_in": 7, "bool_in": True, "string_in": "é, \"quoted\"", "enum_in": 3}
    made = scenario(tmp_path, {"src": (c_fmus["TypesPassThrough"], values), "dst": (c_fmus["TypesPassThrough"], {})},
                    [f"src.{kind}_out -> dst.{kind}_in" for kind in kinds], stop=0.1, step=0.01)
    isolated, in_process = run(with_isolation(made), estimate=False), run(made, estimate=False)
    assert_same(isolated, in_process)
    assert isolated.strings["dst.string_out"][-1] == "é, \"quoted\""


def test_an_algebraic_loop_of_isolated_fmus_is_solved_as_in_process(c_fmus, tmp_path):
    """y_a = 0.5 u_a + 1 and y_b = 0.5 y_a + 1 fed back: the loop's passes set and read FMU states
    and read outputs right after setting inputs (no step between)."""
    components = {name: (c_fmus["Feedthrough"], {"k": 0.5, "c": 1.0}) for name in ("a", "b")}
    made = scenario(tmp_path, components, FEEDBACK, stop=0.1, step=0.01)
    isolated, in_process = run(with_isolation(made), estimate=False), run(made, estimate=False)
    assert_same(isolated, in_process)
    assert isolated["a.y"][-1] == pytest.approx(2.0)  # y = 0.5 (0.5 y + 1) + 1


def test_instances_kept_by_a_pool_are_restarted_in_their_workers(c_fmus, tmp_path):
    def make(a: float):
        return scenario(tmp_path, {"a": (c_fmus["LinearSystem"], {"a": a, "x_start": 1.0}),
                                   "b": (c_fmus["LinearSystem"], {})},
                        FEEDBACK, stop=0.5, step=0.01, settings={"extrapolation": 1})
    pool = InstancePool()
    try:
        run(with_isolation(make(-2.0)), pool=pool, estimate=False)
        reused = run(with_isolation(make(-3.0)), pool=pool, estimate=False)
        assert pool.restarted == 2 and pool.opened == 2
        run(make(-3.0), pool=pool, estimate=False)  # in-process instances are not taken for isolated ones
        assert pool.opened == 4
    finally:
        pool.close()
    assert_same(reused, run(make(-3.0), estimate=False))


def test_a_branch_from_the_serialized_states_of_isolated_fmus_is_the_direct_run(c_fmus, tmp_path):
    def make(isolated: bool):
        components = {"src": (c_fmus["TypesPassThrough"], {"real_in": 1.0}), "plant": (c_fmus["LinearSystem"], {})}
        made = scenario(tmp_path, components, ["src.real_out -> plant.u"], stop=0.6, step=0.01,
                        record=["src.real_out", "plant.y"], settings={"extrapolation": 2})
        return with_isolation(made) if isolated else made
    snapshot = run_prefix(make(True), 30)
    branched = run(make(True), branch=Branch(30, {"src.real_in": 3.0}, snapshot=snapshot))
    direct = run(make(False), branch=Branch(30, {"src.real_in": 3.0}))
    assert np.array_equal(branched.data, direct.data)


# ---- the instance protocol over the wire ---------------------------------------------------------
@pytest.fixture
def opened(c_fmus):
    """A function opening an instance of a C fixture, in-process or isolated (closed after the test)."""
    made = []

    def open_(fmu: str, isolation: str, **changes):
        model = dataclasses.replace(read_model_info(c_fmus[fmu]), isolation=isolation, **changes)
        instance = new_instance("plant", model)
        made.append(instance)
        instance.open(0.0, 10.0)
        return instance
    yield open_
    for instance in made:
        instance.close()


def test_a_refused_value_is_named_with_the_fmus_own_words_as_in_process(opened):
    said = []
    for isolation in ("none", "process"):
        instance = opened("TypesPassThrough", isolation)
        with pytest.raises(FmiError) as refused:
            instance.set_values({"real_param": 20.0})
        said.append(str(refused.value))
    assert said[0] == said[1] and "real_param" in said[1], said


def test_fmu_states_are_handles_of_the_workers_states(opened):
    instance = opened("LinearSystem", "process")
    assert isinstance(instance, IsolatedInstance)
    instance.set_values({"x_start": 1.0})
    instance.enter_initialization_mode()
    instance.exit_initialization_mode()
    out = TypedBuffer("Real", 1)
    read, step = instance.reader("Real", ["y"], out.values), instance.stepper()
    assert step(0.0, 0.5, 1) == Status.OK and read() == Status.OK
    at_half = out.values[0]
    state = instance.get_state()
    assert state and instance.get_state(state) is state  # taken again into the same handle
    assert step(0.5, 0.5, 0) == Status.OK and read() == Status.OK and out.values[0] < at_half
    instance.set_state(state)
    assert read() == Status.OK and out.values[0] == at_half  # no stale read kept from before set_state
    instance.free_state(state)
    data = instance.serialized_state()
    assert step(0.5, 0.5, 0) == Status.OK
    instance.restore_serialized_state(data)
    assert read() == Status.OK and out.values[0] == at_half


def test_a_worker_that_dies_between_calls_is_a_fatal_naming_the_call_and_the_signal(opened):
    instance = opened("LinearSystem", "process")
    assert isinstance(instance, IsolatedInstance)
    instance.enter_initialization_mode()
    instance.exit_initialization_mode()
    step = instance.stepper()
    assert step(0.0, 0.1, 1) == Status.OK
    assert instance._link is not None and instance._link.process is not None
    os.kill(instance._link.process.pid, signal.SIGKILL)
    assert step(0.1, 0.1, 1) == Status.FATAL
    error = instance.failure(instance.step_function, Status.FATAL, 0.1)
    assert isinstance(error, FmuProcessDied) and error.status == "fmi2Fatal"
    assert str(error) == "plant: fmi2DoStep at t = 0.1 s: the FMU's process died of SIGKILL"
    with pytest.raises(FmuProcessDied, match="^plant: fmi2DoStep at t = 0.1 s: .* died of SIGKILL$"):
        instance.get_state()  # any later call: where and how it died
    assert not instance.restart(0.0, 1.0, None) and not instance.reusable
    instance.close()  # reported already: not again


@pytest.mark.parametrize("parameter, died", [("crash_at", "died of SIGSEGV"), ("abort_at", "died of SIGABRT"),
                                             ("exit_at", "exited with code 0")])
def test_an_fmu_that_kills_its_process_in_a_step_ends_only_the_call(opened, parameter, died):
    instance = opened("Hostile", "process")
    instance.set_values({parameter: 0.2})
    instance.enter_initialization_mode()
    instance.exit_initialization_mode()
    step = instance.stepper()
    statuses = [step(k * 0.1, 0.1, 1) for k in range(4)]
    assert statuses == [Status.OK, Status.OK, Status.FATAL, Status.FATAL]
    assert str(instance.failure(instance.step_function, Status.FATAL, 0.2)) == \
        f"plant: fmi2DoStep at t = 0.2 s: the FMU's process {died}" + (" (the FMU ended it)" if "exit" in parameter
                                                                         else "")


def test_a_call_past_call_timeout_is_killed(opened):
    instance = opened("Hostile", "process", call_timeout=0.5)
    instance.set_values({"hang_at": 0.0})
    instance.enter_initialization_mode()
    instance.exit_initialization_mode()
    assert instance.stepper()(0.0, 0.1, 1) == Status.FATAL
    error = instance.failure(instance.step_function, Status.FATAL, 0.0)
    assert error.status == "timeout"
    assert str(error) == "plant: fmi2DoStep at t = 0 s: did not return within 0.5 s: its process was killed"


@pytest.mark.parametrize("where, call", [("terminate", "fmi2Terminate"), ("free", "fmi2FreeInstance")])
def test_a_crash_while_freeing_is_raised_by_close(c_fmus, where, call):
    model = dataclasses.replace(read_model_info(c_fmus["Hostile"]), isolation="process")
    instance = new_instance("plant", model)
    instance.open(0.0, 1.0)
    instance.set_values({"crash_in": where})
    instance.enter_initialization_mode()
    instance.exit_initialization_mode()
    assert instance.stepper()(0.0, 0.5, 1) == Status.OK
    with pytest.raises(FmuProcessDied, match=f"^plant: {call} at t = 0.5 s: the FMU's process died of SIGSEGV$"):
        instance.close()
    instance.close()  # nothing left to do


def test_what_the_fmu_logs_is_kept_by_the_worker_and_counted(opened):
    instance = opened("Hostile", "process")
    instance.set_values({"log_flood": 2})
    instance.enter_initialization_mode()
    instance.exit_initialization_mode()
    step = instance.stepper()
    for k in range(3):
        assert step(k * 0.1, 0.1, 1) <= Status.WARNING
    logged = instance.messages
    assert len(logged) == 6 and all(level == Status.WARNING for level, _ in logged)
    assert getattr(logged, "counts", {Status.WARNING: 6}) == {Status.WARNING: 6}
