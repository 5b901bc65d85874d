"""The FMI 2.0 Model Exchange C fixtures of tests/fixtures/c_fmus (LinearSystemME, TimerME, on the ME
layer common_me/): built, valid, Model Exchange only, exporting every function of fmi2Functions.h;
under fmpy.simulate_fmu(fmi_type="ModelExchange") equal to closed forms (CVode integrates them); and
call by call through fmpy's FMU2Model: the state machine of FMI 2.0 section 3.2.3 and its refusals,
event iteration, termination, FMU states. Expected numbers come from closed forms, never from a run."""

from __future__ import annotations

import ctypes
import math
import re
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest
from fmpy import extract, read_model_description, simulate_fmu
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import (
    FMU2Model,
    fmi2CallbackFunctions,
    fmi2CallbackLoggerTYPE,
    fmi2CoSimulation,
    fmi2EventInfo,
    fmi2ModelExchange,
)
from fmpy.validation import validate_fmu

from tests.fixtures.c_fmus.build import FMI_HEADERS, fmu_names

OK, ERROR = 0, 3
ME = ("LinearSystemME", "TimerME")


@pytest.fixture(scope="module")
def unzipped(c_fmus, tmp_path_factory) -> dict[str, Path]:
    root = tmp_path_factory.mktemp("me")
    return {name: Path(extract(str(c_fmus[name]), unzipdir=str(root / name))) for name in fmu_names("me")}


def status_of(call, *args) -> int:
    """The FMI status of an fmpy FMI 2 call (fmpy raises above fmi2Warning)."""
    try:
        call(*args)
    except FMICallException as exc:
        return exc.status
    return OK


def doubles(*values: float):
    return (ctypes.c_double * max(len(values), 1))(*values)


class Model:
    """One FMU2Model instance of an ME fixture, logging on; `messages` holds what it logged (the FMU
    passes finished text, so the logger needs no printf formatting)."""

    def __init__(self, folder: Path, kind: int = fmi2ModelExchange):
        self.md = read_model_description(str(folder))
        self.vr = {v.name: v.valueReference for v in self.md.modelVariables}
        self.messages: list[str] = []
        self._logger = fmi2CallbackLoggerTYPE(lambda _e, _n, _s, _c, text: self.messages.append(text.decode()))
        self.callbacks = fmi2CallbackFunctions()
        self.callbacks.logger = self._logger
        self.fmu = FMU2Model(guid=self.md.guid, unzipDirectory=str(folder), instanceName="instance",
                             modelIdentifier=self.md.modelExchange.modelIdentifier)
        self.fmu.callbacks = self.callbacks
        self.fmu.component = self.fmu.fmi2Instantiate(b"instance", kind, self.md.guid.encode(),
                                                      (folder / "resources").as_uri().encode(),
                                                      ctypes.byref(self.callbacks), 0, 1)

    def to_event_mode(self, start: float = 0.0, **values) -> tuple:
        """setupExperiment, values in initialization mode, exitInitializationMode; the first
        newDiscreteStates."""
        self.fmu.setupExperiment(startTime=start)
        self.fmu.enterInitializationMode()
        self.set(**values)
        self.fmu.exitInitializationMode()
        return self.fmu.newDiscreteStates()

    def set(self, **values) -> None:
        for name, value in values.items():
            setter = self.fmu.setInteger if isinstance(value, int) else self.fmu.setReal
            setter([self.vr[name]], [value])

    def get(self, name: str):
        getter = {"Real": self.fmu.getReal, "Integer": self.fmu.getInteger, "Boolean": self.fmu.getBoolean}
        return getter[self.md.modelVariables[self.vr[name]].type]([self.vr[name]])[0]

    def call(self, function: str, *args) -> int:
        """The status of the raw fmi2 function on this instance."""
        return status_of(getattr(self.fmu, function), self.fmu.component, *args)

    def close(self) -> None:
        if self.fmu.component:
            self.fmu.fmi2FreeInstance(self.fmu.component)
        self.fmu.freeLibrary()

    def __enter__(self) -> Model:
        return self

    def __exit__(self, *exc_info) -> None:
        self.close()


# ---- the build ---------------------------------------------------------------------------------
def test_me_fixtures_are_built_valid_model_exchange_only_and_export_every_fmi2_function(c_fmus, unzipped):
    assert fmu_names("me") == ME and set(ME) <= set(c_fmus) and set(fmu_names("all")) == set(c_fmus)
    assert not set(ME) & (set(fmu_names()) | set(fmu_names(None)))  # the Co-Simulation suites do not see them
    declared = set(re.findall(r"FMI2_Export\s+\w+TYPE\s+(fmi2\w+);", (FMI_HEADERS / "fmi2Functions.h").read_text()))
    assert len(declared) == 44
    nm = shutil.which("nm")
    for name, indicators in zip(ME, (0, 1)):
        assert validate_fmu(str(c_fmus[name])) == []
        md = read_model_description(str(c_fmus[name]))
        assert md.coSimulation is None and md.modelExchange.modelIdentifier == name
        assert (md.numberOfContinuousStates, md.numberOfEventIndicators) == (1, indicators)
        assert md.modelExchange.canGetAndSetFMUstate and md.modelExchange.canSerializeFMUstate
        assert md.modelExchange.needsCompletedIntegratorStep == (name == "TimerME")
        binary = unzipped[name] / "binaries" / "linux64" / f"{name}.so"
        assert all(hasattr(ctypes.CDLL(str(binary)), f) for f in declared)
        if nm:  # nothing but the FMI 2 functions is visible
            symbols = subprocess.run([nm, "-D", "--defined-only", str(binary)], capture_output=True, text=True,
                                     check=True).stdout.split()[2::3]
            assert set(symbols) == declared, name


# ---- under fmpy.simulate_fmu ----------------------------------------------------------------------
@pytest.mark.parametrize(("start", "closed_form"), [
    ({"u": 1.0}, lambda t: -np.expm1(-t)),
    ({"u": 0.5, "a": -2.0, "b": 3.0, "x_start": 1.0}, lambda t: 0.75 + 0.25 * np.exp(-2 * t)),
])
def test_linear_system_me_is_the_closed_form(c_fmus, start, closed_form):
    result = simulate_fmu(str(c_fmus["LinearSystemME"]), fmi_type="ModelExchange", start_values=start,
                          relative_tolerance=1e-8, output_interval=0.1)
    t = result["time"]
    np.testing.assert_allclose(t, np.arange(21) * 0.1, rtol=0, atol=1e-12)
    assert result["y"][0] == closed_form(0.0)  # x = x_start exactly
    # CVode: rtol 1e-8 and atol 1e-8 (= rtol * nominal 1); sampled from 0.1 on, y >= 0.095
    np.testing.assert_allclose(result["y"][1:], closed_form(t[1:]), rtol=1e-6, atol=0)


def timer_run(c_fmus, **start):
    calls: list[str] = []
    result = simulate_fmu(str(c_fmus["TimerME"]), fmi_type="ModelExchange", output_interval=0.09, start_values=start,
                          output=["x", "ticks", "crossed", "completed_steps"], fmi_call_logger=calls.append)
    return result, calls


def test_timer_me_time_events_state_event_and_completed_steps(c_fmus):
    result, calls = timer_run(c_fmus)  # samples every 0.09 s (none at a tick or 0.6), before and after every event
    t, ticks = result["time"], result["ticks"]
    assert t[-1] == 2.0 and np.all(np.diff(t) >= 0)
    np.testing.assert_allclose(result["x"], t, rtol=0, atol=1e-9)  # x' = 1
    changes = np.flatnonzero(np.diff(ticks))
    assert list(t[changes]) == list(t[changes + 1]) == [0.25 * k for k in range(1, 9)]  # at k period exactly
    assert list(ticks[changes + 1]) == list(range(1, 9))
    away = np.abs(t / 0.25 - np.round(t / 0.25)) > 1e-6
    assert np.array_equal(ticks[away], np.floor(t[away] / 0.25).astype(int))
    crossing = np.flatnonzero(np.diff(result["crossed"].astype(int)))
    assert len(crossing) == 1 and t[crossing[0]] == t[crossing[0] + 1]  # one state event, recorded around it
    assert t[crossing[0]] == pytest.approx(0.6, abs=1e-9) and not np.isclose(0.6 / 0.09, round(0.6 / 0.09))
    assert not result["crossed"][: crossing[0] + 1].any() and result["crossed"][crossing[0] + 1:].all()
    completed = sum(c.startswith("fmi2CompletedIntegratorStep(") for c in calls)
    assert completed > 2 / 0.09 and result["completed_steps"][-1] == completed
    assert np.all(np.diff(result["completed_steps"]) >= 0)


def test_timer_me_terminates_when_ticks_reach_stop_ticks(c_fmus):
    result, calls = timer_run(c_fmus, stop_ticks=3)
    assert result["time"][-1] == 0.75 and result["ticks"][-1] == 2  # fmpy records before the event, then stops
    events = [c for c in calls if c.startswith("fmi2NewDiscreteStates(")]
    assert "terminateSimulation=1" in events[-1] and all("terminateSimulation=0" in c for c in events[:-1])
    assert calls[-2].startswith("fmi2Terminate(")


# ---- call by call: the ME calling sequence -------------------------------------------------------
def test_timer_me_call_by_call_event_iteration_and_termination(unzipped):
    with Model(unzipped["TimerME"]) as m:
        assert m.to_event_mode(stop_ticks=3) == (False, False, False, False, True, 0.25)
        assert (m.get("ticks"), m.get("crossed"), m.get("completed_steps")) == (0, 0, 0)
        m.fmu.enterContinuousTimeMode()
        m.fmu.setTime(0.7)
        m.fmu.setContinuousStates(doubles(0.7), 1)
        dx, z, nominal = doubles(0.0), doubles(0.0), doubles(0.0)
        m.fmu.getDerivatives(dx, 1)
        m.fmu.getEventIndicators(z, 1)
        m.fmu.getNominalsOfContinuousStates(nominal, 1)
        assert (dx[0], z[0], nominal[0]) == (1.0, 0.7 - 0.6, 1.0)
        assert m.get("der(x)") == 1.0
        assert m.fmu.completedIntegratorStep() == (False, False) and m.get("completed_steps") == 1
        m.fmu.enterEventMode()  # ticks at 0.25 and 0.5 are due: one per call, event iteration
        assert m.fmu.newDiscreteStates() == (True, False, False, False, True, 0.5)
        assert (m.get("ticks"), m.get("crossed")) == (1, 1)
        assert m.fmu.newDiscreteStates() == (False, False, False, False, True, 0.75)
        m.fmu.setTime(0.75)
        assert m.fmu.newDiscreteStates()[:2] == (False, True) and m.get("ticks") == 3  # stop_ticks
        m.fmu.terminate()
        assert m.get("ticks") == 3 and m.call("fmi2SetTime", 1.0) == ERROR


def test_linear_system_me_call_by_call(unzipped):
    with Model(unzipped["LinearSystemME"]) as m:
        m.fmu.setupExperiment(startTime=0.0)
        m.fmu.enterInitializationMode()
        m.set(x_start=2.0, a=-0.5, u=1.0)
        x = doubles(0.0)
        m.fmu.getContinuousStates(x, 1)
        assert x[0] == 2.0 and m.get("y") == 2.0 and m.get("der(x)") == -0.5 * 2.0 + 1.0
        m.fmu.exitInitializationMode()
        assert m.fmu.newDiscreteStates() == (False, False, False, False, False, 0.0)
        m.fmu.enterContinuousTimeMode()
        m.fmu.setContinuousStates(doubles(3.0), 1)
        m.set(u=4.0)  # a continuous-time input: settable in ContinuousTimeMode
        dx = doubles(0.0)
        m.fmu.getDerivatives(dx, 1)
        assert dx[0] == -0.5 * 3.0 + 4.0 and m.get("y") == 3.0
        assert m.call("fmi2SetReal", (ctypes.c_uint * 1)(m.vr["b"]), 1, doubles(2.0)) == ERROR
        assert m.messages[-1] == ("fmi2SetReal: b cannot be set in state ContinuousTimeMode "
                                  "(only continuous-time inputs)")


# ---- call by call: refusals ------------------------------------------------------------------------
def drive(m: Model, state: str) -> None:
    """From Instantiated to `state`."""
    if state == "Instantiated":
        return
    m.fmu.enterInitializationMode()
    if state != "InitializationMode":
        m.fmu.exitInitializationMode()
        m.fmu.newDiscreteStates()
    if state in ("ContinuousTimeMode", "Terminated"):
        m.fmu.enterContinuousTimeMode()
    if state == "Terminated":
        m.fmu.terminate()


ILLEGAL = {  # state: fmi2 functions (with their arguments) that FMI 2.0 section 3.2.3 does not allow in it
    "Instantiated": [("fmi2GetDerivatives", doubles(0), 1), ("fmi2GetContinuousStates", doubles(0), 1),
                     ("fmi2GetEventIndicators", doubles(0), 1), ("fmi2SetTime", 0.0), ("fmi2EnterEventMode",),
                     ("fmi2ExitInitializationMode",), ("fmi2GetReal", (ctypes.c_uint * 1)(0), 1, doubles(0))],
    "InitializationMode": [("fmi2GetDerivatives", doubles(0), 1), ("fmi2SetContinuousStates", doubles(0), 1),
                           ("fmi2EnterContinuousTimeMode",), ("fmi2Terminate",), ("fmi2SetTime", 0.0)],
    "EventMode": [("fmi2SetContinuousStates", doubles(0), 1), ("fmi2EnterInitializationMode",),
                  ("fmi2CompletedIntegratorStep", 1, ctypes.byref(ctypes.c_int()), ctypes.byref(ctypes.c_int()))],
    "ContinuousTimeMode": [("fmi2NewDiscreteStates", ctypes.byref(fmi2EventInfo())), ("fmi2EnterContinuousTimeMode",),
                           ("fmi2SetInteger", (ctypes.c_uint * 1)(7), 1, (ctypes.c_int * 1)(5))],
    "Terminated": [("fmi2SetTime", 1.0), ("fmi2SetContinuousStates", doubles(0), 1), ("fmi2EnterEventMode",),
                   ("fmi2Terminate",)],
}


@pytest.mark.parametrize("state", list(ILLEGAL))
def test_illegal_calls_are_refused_and_logged_then_reset_recovers(unzipped, state):
    with Model(unzipped["TimerME"]) as m:
        for function, *args in ILLEGAL[state]:
            drive(m, state)
            assert m.call(function, *args) == ERROR, (state, function)
            assert m.messages[-1] == f"{function}: illegal call in state {state}"
            assert m.call("fmi2EnterEventMode") == ERROR  # state Error now
            assert m.messages[-1] == "fmi2EnterEventMode: illegal call in state Error"
            m.fmu.reset()  # back to Instantiated


def test_wrong_sizes_co_simulation_calls_and_instantiation_are_refused(unzipped):
    with Model(unzipped["TimerME"]) as m:
        drive(m, "ContinuousTimeMode")
        assert m.call("fmi2GetDerivatives", doubles(0, 0), 2) == ERROR
        assert m.messages[-1] == "fmi2GetDerivatives: 2 values given, the model has 1 continuous states"
        m.fmu.reset()
        drive(m, "EventMode")
        assert m.call("fmi2GetEventIndicators", doubles(0), 0) == ERROR
        assert "the model has 1 event indicators" in m.messages[-1]
        double, pointer = ctypes.c_double, ctypes.c_void_p
        for function, argtypes, *args in [("fmi2DoStep", [double, double, ctypes.c_int], 0.0, 0.1, 1),
                                          ("fmi2CancelStep", []),
                                          ("fmi2GetRealStatus", [ctypes.c_int, pointer], 2, ctypes.byref(double()))]:
            m.fmu.reset()
            c_function = getattr(m.fmu.dll, function)  # FMU2Model binds no Co-Simulation function
            c_function.argtypes, c_function.restype = [pointer, *argtypes], ctypes.c_int
            assert c_function(m.fmu.component, *args) == ERROR
            assert m.messages[-1] == f"{function}: a Co-Simulation function; TimerME is a Model Exchange FMU only"
    with Model(unzipped["TimerME"], kind=fmi2CoSimulation) as m:
        assert not m.fmu.component
        assert m.messages == ["fmi2Instantiate: TimerME is a Model Exchange FMU only"]


# ---- FMU states ------------------------------------------------------------------------------------
def test_fmu_state_round_trip_and_serialization(unzipped):
    with Model(unzipped["TimerME"]) as m:
        m.to_event_mode()
        m.fmu.enterContinuousTimeMode()
        m.fmu.setTime(0.3)
        m.fmu.setContinuousStates(doubles(0.3), 1)
        m.fmu.completedIntegratorStep()
        state = m.fmu.getFMUstate()
        serialized = m.fmu.serializeFMUstate(state)
        m.fmu.enterEventMode()  # move on: t = 0.8, ticks 3
        m.fmu.setTime(0.8)
        while m.fmu.newDiscreteStates()[0]:
            pass
        assert (m.get("ticks"), m.get("crossed"), m.get("x")) == (3, 0, 0.3)  # x changes in continuous time only
        copy = m.fmu.deSerializeFMUstate(serialized)
        for snapshot in (state, copy):
            m.fmu.setFMUstate(snapshot)  # back in ContinuousTimeMode at t = 0.3
            assert (m.get("x"), m.get("ticks"), m.get("crossed"), m.get("completed_steps")) == (0.3, 0, 0, 1)
            z = doubles(0.0)
            m.fmu.getEventIndicators(z, 1)
            assert z[0] == pytest.approx(0.3 - 0.6, abs=1e-15)
            assert m.fmu.completedIntegratorStep() == (False, False)  # allowed: ContinuousTimeMode
            m.fmu.setTime(0.3 + math.ulp(0.3))
        m.fmu.freeFMUstate(state)
        m.fmu.freeFMUstate(copy)
