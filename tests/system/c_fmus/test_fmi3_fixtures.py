"""The FMI 3.0 C conformance FMUs of tests/fixtures/c_fmus (InertiaChain3, LinearSystem3, Feedthrough3,
Integrator3, on the FMI 3.0 Co-Simulation layer common3/fmu3_common.c): built, valid, exporting every
function of fmi3Functions.h; under fmpy.simulate_fmu equal to closed forms (and InertiaChain3 to
InertiaChain bit for bit); and call by call through fmpy's FMU3Slave: output derivatives,
Integrator3's intermediate updates, FMU states, and the state machine's refusals. Expected numbers
come from closed forms, never from a run."""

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
from fmpy.fmi3 import FMU3Slave, fmi3InstanceEnvironment, fmi3IntermediateUpdateCallback, fmi3LogMessageCallback
from fmpy.validation import validate_fmu

from tests.fixtures.c_fmus.build import FMI_HEADERS, build_all, fmu_names

OK, ERROR = 0, 3
FMI3 = ("Feedthrough3", "InertiaChain3", "Integrator3", "LinearSystem3")


@pytest.fixture(scope="module")
def fmus3(c_fmus) -> dict[str, Path]:
    """{name: FMU path} of the FMI 3.0 fixtures, which c_fmus (build_all) finds by name."""
    return {name: c_fmus[name] for name in fmu_names("3.0")}


@pytest.fixture(scope="module")
def unzipped(fmus3, tmp_path_factory) -> dict[str, Path]:
    root = tmp_path_factory.mktemp("fmi3")
    return {name: Path(extract(str(fmu), unzipdir=str(root / name))) for name, fmu in fmus3.items()}


def status_of(call, *args) -> int:
    """The FMI status of an fmpy FMI 3 call (fmpy raises above fmi3Warning)."""
    try:
        call(*args)
    except FMICallException as exc:
        return exc.status
    return OK


class Slave3:
    """One FMU3Slave instance of a fixture, logging on; `messages` holds what it logged. `on_update(slave,
    time, set_requested, get_allowed, step_finished)` is its intermediateUpdate callback, if given."""

    def __init__(self, folder: Path, on_update=None, **instantiate):
        self.md = read_model_description(str(folder))
        self.vr = {v.name: v.valueReference for v in self.md.modelVariables}
        self.messages: list[str] = []
        self.fmu = FMU3Slave(guid=self.md.guid, unzipDirectory=str(folder), instanceName="instance",
                             modelIdentifier=self.md.coSimulation.modelIdentifier)
        update = None if on_update is None else lambda _e, t, s, g, f, *_: on_update(self, t, s, g, f)
        self.fmu.instantiate(loggingOn=True, logMessage=lambda _e, _s, _c, text: self.messages.append(text.decode()),
                             intermediateUpdate=update, **instantiate)

    def initialize(self, start: float = 0.0, **values: float) -> None:
        self.set(**values)
        self.fmu.enterInitializationMode(startTime=start)
        self.fmu.exitInitializationMode()

    def set(self, **values) -> None:
        for name, value in values.items():
            setter = self.fmu.setInt32 if isinstance(value, int) else self.fmu.setFloat64
            setter([self.vr[name]], [value])

    def get(self, name: str) -> float:
        return self.fmu.getFloat64([self.vr[name]])[0]

    def step(self, t: float, h: float) -> int:
        return status_of(self.fmu.doStep, t, h)

    def close(self) -> None:
        if self.fmu.component:
            self.fmu.fmi3FreeInstance(self.fmu.component)
        self.fmu.freeLibrary()

    def __enter__(self) -> Slave3:
        return self

    def __exit__(self, *exc_info) -> None:
        self.close()


# ---- the build ---------------------------------------------------------------------------------
def test_build_all_builds_both_versions(c_fmus):
    assert set(fmu_names("3.0")) == set(FMI3) and set(fmu_names(None)) == set(fmu_names()) | set(FMI3)
    assert set(c_fmus) == set(fmu_names("all"))
    assert build_all(c_fmus["Integrator3"].parent) == c_fmus  # cached


def test_fmi3_fixtures_are_built_valid_and_export_every_fmi3_function(fmus3, unzipped):
    declared = set(re.findall(r"FMI3_Export\s+\w+TYPE\s+(fmi3\w+);", (FMI_HEADERS / "fmi3Functions.h").read_text()))
    assert len(declared) == 75
    nm = shutil.which("nm")
    for name, fmu in fmus3.items():
        assert validate_fmu(str(fmu)) == []
        md = read_model_description(str(fmu))
        assert md.fmiVersion == "3.0" and md.defaultExperiment.stepSize is not None
        binary = unzipped[name] / "binaries" / "x86_64-linux" / f"{md.coSimulation.modelIdentifier}.so"
        assert md.guid.encode() in binary.read_bytes()
        library = ctypes.CDLL(str(binary))
        assert all(hasattr(library, f) for f in declared)
        if nm:  # nothing but the FMI 3 functions is visible
            symbols = subprocess.run([nm, "-D", "--defined-only", str(binary)], capture_output=True, text=True,
                                     check=True).stdout.split()[2::3]
            assert set(symbols) == declared, name


# ---- under fmpy.simulate_fmu ----------------------------------------------------------------------
def signal(name: str, t, values) -> np.ndarray:
    return np.array(list(zip(t, values)), dtype=[("time", float), (name, float)])


def test_linear_system3_step_response_under_simulate_fmu(fmus3):
    result = simulate_fmu(str(fmus3["LinearSystem3"]), fmi_type="CoSimulation", input=signal("u", [0, 2], [1, 1]))
    t = result["time"]
    assert len(t) == 201 and t[-1] == pytest.approx(2.0)
    np.testing.assert_allclose(result["y"], 1 - np.exp(-t), rtol=0, atol=1e-12)  # a = -1, b = 1: exact, u held
    result = simulate_fmu(str(fmus3["LinearSystem3"]), fmi_type="CoSimulation", input=signal("u", [0, 2], [1, 1]),
                          start_values={"a": -2.0, "b": 3.0, "x_start": 0.5})
    t = result["time"]
    np.testing.assert_allclose(result["y"], 0.5 * np.exp(-2 * t) + 1.5 * (1 - np.exp(-2 * t)), rtol=0, atol=1e-12)


def test_feedthrough3_under_simulate_fmu_and_at_once(fmus3, unzipped):
    result = simulate_fmu(str(fmus3["Feedthrough3"]), fmi_type="CoSimulation", input=signal("u", [0, 1], [0, 1]),
                          start_values={"k": 2.0, "c": -1.0})
    t = result["time"]
    t_in = np.concatenate([[0.0], t[:-1]])  # fmpy records after the step: y shows the input of the step's start
    np.testing.assert_allclose(result["y"], 2 * t_in - 1, rtol=0, atol=1e-12)
    with Slave3(unzipped["Feedthrough3"]) as s:
        s.initialize(k=0.5, c=1.0)
        s.set(u=3.0)
        assert s.get("y") == 2.5  # direct feedthrough: no step needed
        s.set(k=-0.8)  # tunable in Step Mode
        assert s.get("y") == pytest.approx(-1.4, abs=1e-15)


def test_integrator3_under_simulate_fmu_holds_the_input_over_each_step(fmus3):
    result = simulate_fmu(str(fmus3["Integrator3"]), fmi_type="CoSimulation", input=signal("u", [0, 1], [1, 2]),
                          start_values={"x_start": 0.5, "substeps": 4})
    k, h = np.arange(11), 0.1
    np.testing.assert_allclose(result["time"], k * h, rtol=0, atol=1e-12)
    # no intermediate update: u(t_j) = 1 + t_j held over [t_j, t_j+1]
    np.testing.assert_allclose(result["x"], 0.5 + k * h + h * h * k * (k - 1) / 2, rtol=0, atol=1e-12)


def test_inertia_chain3_equals_inertia_chain_bit_for_bit(c_fmus, fmus3):
    t = np.linspace(0, 0.5, 51)
    tau = signal("tau", t, np.sin(2 * np.pi * 3 * t))
    runs = [simulate_fmu(str(fmu), fmi_type="CoSimulation", input=tau, stop_time=0.5)
            for fmu in (c_fmus["InertiaChain"], fmus3["InertiaChain3"])]
    assert len(runs[0]) == 501 and np.max(np.abs(runs[0]["phi1"])) > 1e-4
    for column in ("time", "phi1", "phi2"):
        assert np.array_equal(runs[0][column], runs[1][column]), column


# ---- output derivatives -----------------------------------------------------------------------------
def test_output_derivatives(unzipped):
    with Slave3(unzipped["LinearSystem3"]) as s:
        s.initialize(a=-2.0, b=3.0, x_start=0.5)
        s.set(u=1.5)
        assert s.fmu.getOutputDerivatives([s.vr["y"]], [1]) == [-2.0 * 0.5 + 3.0 * 1.5]
        assert s.step(0.0, 0.1) == OK
        x = s.get("y")
        assert x == pytest.approx(0.5 * math.exp(-0.2) + 2.25 * (1 - math.exp(-0.2)), abs=1e-15)
        assert s.fmu.getOutputDerivatives([s.vr["y"]], [1]) == [-2.0 * x + 3.0 * 1.5]
        assert status_of(s.fmu.getOutputDerivatives, [s.vr["y"]], [2]) == ERROR
        assert s.messages[-1] == "fmi3GetOutputDerivatives: order 2 is not in 1..1 (maxOutputDerivativeOrder)"
    with Slave3(unzipped["Integrator3"]) as s:
        s.initialize()
        s.set(u=-0.25)
        assert s.fmu.getOutputDerivatives([s.vr["x"]], [1]) == [-0.25]  # dx/dt = u
        assert status_of(s.fmu.getOutputDerivatives, [s.vr["u"]], [1]) == ERROR
        assert s.messages[-1] == "fmi3GetOutputDerivatives: u is not an output"
    with Slave3(unzipped["Feedthrough3"]) as s:
        s.initialize()
        assert status_of(s.fmu.getOutputDerivatives, [s.vr["y"]], [1]) == ERROR
        assert "not supported (maxOutputDerivativeOrder=0)" in s.messages[-1]


# ---- Integrator3's intermediate updates ---------------------------------------------------------------
STEPS = [0.1, 0.1, 0.25, 0.05, 0.3, 0.2]  # variable steps to t = 1


def run_with_updates(folder: Path, on_update, substeps: int = 4) -> tuple[Slave3, list[float]]:
    s = Slave3(folder, on_update)
    s.initialize(substeps=substeps)
    t, xs = 0.0, []
    for h in STEPS:
        assert s.step(t, h) == OK, s.messages
        t += h
        xs.append(s.get("x"))
    return s, xs


def test_integrator3_intermediate_update_setting_u_2t_gives_x_t_squared(unzipped):
    calls = []

    def on_update(s: Slave3, t: float, set_requested: bool, get_allowed: bool, finished: bool) -> None:
        calls.append((t, set_requested, get_allowed, finished, s.get("x")))
        if set_requested:
            s.set(u=2 * t)

    s, xs = run_with_updates(unzipped["Integrator3"], on_update)
    try:
        ends = np.cumsum(STEPS)
        np.testing.assert_allclose(xs, ends ** 2, rtol=0, atol=1e-12)  # the trapezoid is exact for u linear in t
        assert s.get("u") == pytest.approx(2.0)  # the last value set, at t + h
        assert len(calls) == 2 * 4 * len(STEPS)
        starts = np.concatenate([[0.0], ends[:-1]])
        times = np.concatenate([a + (b - a) * np.arange(1, 5) / 4 for a, b in zip(starts, ends)])
        tentative, accepted = calls[0::2], calls[1::2]
        assert all(c[1:4] == (True, True, False) for c in tentative)  # set requested, get allowed, not finished
        assert all(c[1:4] == (False, True, True) for c in accepted)
        np.testing.assert_allclose([c[0] for c in accepted], times, rtol=0, atol=1e-12)
        assert [c[0] for c in tentative] == [c[0] for c in accepted]
        np.testing.assert_allclose([c[4] for c in accepted], times ** 2, rtol=0, atol=1e-12)
        before = np.concatenate([[0.0], times[:-1]])  # tentative: u held at 2 t_(i-1) over the substep
        np.testing.assert_allclose([c[4] for c in tentative], before ** 2 + (times - before) * 2 * before,
                                   rtol=0, atol=1e-12)
    finally:
        s.close()


def test_integrator3_without_setting_u_holds_it(unzipped):
    def read_only(s: Slave3, t: float, *_flags) -> None:
        s.get("x")

    runs = []
    for on_update in (read_only, None):  # a callback that sets nothing, and no callback at all
        with Slave3(unzipped["Integrator3"], on_update) as s:
            s.initialize(x_start=1.0)
            s.set(u=0.7)
            t, xs = 0.0, []
            for h in STEPS:
                assert s.step(t, h) == OK
                t += h
                xs.append(s.get("x"))
            runs.append(xs)
    np.testing.assert_allclose(runs[0], 1.0 + 0.7 * np.cumsum(STEPS), rtol=0, atol=1e-12)
    assert runs[0] == runs[1]


# ---- FMU states ----------------------------------------------------------------------------------
@pytest.mark.parametrize("name", FMI3)
def test_fmu_state_restores_and_serializes_identically(unzipped, name):
    s = Slave3(unzipped[name])
    md = s.md
    h = float(md.defaultExperiment.stepSize)
    inputs = [v.name for v in md.modelVariables if v.causality == "input"]
    outputs = [v.name for v in md.modelVariables if v.causality == "output"]

    def run(slave: Slave3, k0: int) -> list:  # three steps from k0 h: statuses and every output
        rows = []
        for k in range(k0, k0 + 3):
            slave.set(**{i: math.sin(k) for i in inputs})
            rows.append((slave.step(k * h, h), *(slave.get(o) for o in outputs)))
        return rows

    try:
        s.initialize()
        assert all(row[0] == OK for row in run(s, 0))
        state = s.fmu.getFMUState()
        first = run(s, 3)
        s.fmu.setFMUState(state)
        assert run(s, 3) == first
        if md.coSimulation.canSerializeFMUstate:  # fmpy's FMI 2 spelling
            blob = s.fmu.serializeFMUState(state)
            with Slave3(unzipped[name]) as fresh:  # another instance, not even initialized
                fresh.fmu.setFMUState(fresh.fmu.deserializeFMUState(blob))
                assert run(fresh, 3) == first
                assert status_of(fresh.fmu.deserializeFMUState, blob[:-1]) == ERROR
        else:
            assert status_of(s.fmu.serializeFMUState, state) == ERROR
            assert 'not supported (canSerializeFMUState="false")' in s.messages[-1]
        s.fmu.freeFMUState(state)
    finally:
        s.close()


# ---- the state machine ---------------------------------------------------------------------------
def test_illegal_calls_return_fmi3_error_and_leave_the_instance_in_error_until_reset(unzipped):
    with Slave3(unzipped["LinearSystem3"]) as s:
        assert s.step(0.0, 0.1) == ERROR
        assert s.messages[-1] == "fmi3DoStep: illegal call in state Instantiated"
        assert status_of(s.fmu.enterInitializationMode) == ERROR
        assert s.messages[-1] == "fmi3EnterInitializationMode: illegal call in state Error"
        assert s.fmu.reset() == OK
        s.initialize()
        assert status_of(lambda: s.set(y=1.0)) == ERROR
        assert s.messages[-1] == "fmi3SetFloat64: y (causality output) cannot be set in state StepMode"
        s.fmu.reset()
        s.initialize()

        def step_after_terminate() -> None:
            s.fmu.doStep(0.0, 0.1)
            s.fmu.terminate()
            s.fmu.doStep(0.1, 0.1)

        refusals = [  # the call, what the FMU logs
            (lambda: s.set(time=1.0), "time (causality independent) cannot be set in state StepMode"),
            (lambda: s.set(a=1.0), "a (causality parameter, not tunable) cannot be set in state StepMode"),
            (lambda: s.fmu.getInt32([0]), "fmi3GetInt32: u (value reference 0) is a Float64 variable"),
            (lambda: s.fmu.getFloat32([0]), "fmi3GetFloat32: u (value reference 0) is a Float64 variable"),
            (lambda: s.fmu.getFloat64([99]), "fmi3GetFloat64: no variable has value reference 99"),
            (lambda: s.fmu.doStep(0.0, -0.1), "fmi3DoStep: needs a finite communication point and a step size > 0"),
            (step_after_terminate, "fmi3DoStep: illegal call in state Terminated"),
            (lambda: s.fmu.enterStepMode(), "fmi3EnterStepMode: illegal call in state StepMode"),
            (lambda: s.fmu.enterEventMode(), 'fmi3EnterEventMode: not supported (hasEventMode="false"'),
            (lambda: s.fmu.fmi3GetNumberOfVariableDependencies(s.fmu.component, 1, ctypes.byref(ctypes.c_size_t())),
             "fmi3GetNumberOfVariableDependencies: not supported"),
            (lambda: s.fmu.fmi3GetNumberOfContinuousStates(s.fmu.component, ctypes.byref(ctypes.c_size_t())),
             "fmi3GetNumberOfContinuousStates: not supported (a Co-Simulation FMU only)"),
        ]
        for call, message in refusals:
            assert status_of(call) == ERROR and message in s.messages[-1], message
            assert status_of(s.get, "time") == OK  # getting is still allowed in state Error
            assert s.step(0.0, 0.1) == ERROR and "illegal call in state Error" in s.messages[-1]
            s.fmu.reset()
            s.initialize()
        assert s.step(0.0, 0.1) == OK and s.get("time") == pytest.approx(0.1)


def test_instantiation_refuses_event_mode_a_wrong_token_and_non_intermediate_variables(unzipped):
    folder = unzipped["Integrator3"]
    with Slave3(folder, requiredIntermediateVariables=[0, 1]) as s:  # u and x: fine
        log: list[bytes] = []
        logger = fmi3LogMessageCallback(lambda _e, _s, _c, text: log.append(text))
        none = fmi3IntermediateUpdateCallback()

        def instantiate(token: str, event_mode: bool = False, required=()) -> bool:
            vrs = (ctypes.c_uint * max(1, len(required)))(*required)
            return bool(s.fmu.fmi3InstantiateCoSimulation(b"other", token.encode(), str(folder).encode(), False, True,
                                                          event_mode, False, vrs, len(required),
                                                          fmi3InstanceEnvironment(), logger, none))

        assert not instantiate(s.md.guid, event_mode=True) and b"has no Event Mode" in log[-1]
        assert not instantiate("{00000000-0000-0000-0000-000000000000}") and b"does not match" in log[-1]
        assert not instantiate(s.md.guid, required=[2]) and b'variable 2 has intermediateUpdate="false"' in log[-1]
        assert s.fmu.fmi3InstantiateModelExchange(b"me", s.md.guid.encode(), b"", False, True,
                                                  fmi3InstanceEnvironment(), logger) is None
        assert b"Co-Simulation FMU only" in log[-1]


def act_in_first_callback(folder: Path, accepted: bool, action) -> tuple[list[int], Slave3]:
    """A step of Integrator3 whose importer does `action` in its first accepted (step finished) or
    tentative callback: the statuses of the action, and the slave (stepped once)."""
    statuses: list[int] = []

    def on_update(s: Slave3, t: float, _set: bool, _get: bool, finished: bool) -> None:
        if not statuses and finished == accepted:
            statuses.append(status_of(action, s))

    s = Slave3(folder, on_update)
    s.initialize()
    assert s.step(0.0, 0.1) == ERROR  # the refused call in the callback fails the step
    return statuses, s


def test_intermediate_update_mode_allows_only_the_intermediate_variables(unzipped):
    refusals = [  # in the first accepted or tentative callback: what the importer does, what is logged
        (True, lambda s: s.set(u=1.0),
         "fmi3SetFloat64: u cannot be set in IntermediateUpdateMode: this callback has "
         "intermediateVariableSetRequested = false"),
        (False, lambda s: s.get("x_start"),
         'fmi3GetFloat64: x_start cannot be read in IntermediateUpdateMode: it has intermediateUpdate="false"'),
        (False, lambda s: s.set(x=1.0),
         "fmi3SetFloat64: x cannot be set in IntermediateUpdateMode: it is not an input"),
        (False, lambda s: s.fmu.doStep(0.5, 0.1), "fmi3DoStep: illegal call in state IntermediateUpdateMode"),
        (True, lambda s: s.fmu.getFMUState(), "fmi3GetFMUState: illegal call in state IntermediateUpdateMode"),
    ]
    for accepted, action, message in refusals:
        statuses, s = act_in_first_callback(unzipped["Integrator3"], accepted, action)
        try:
            assert statuses == [ERROR] and message in s.messages, s.messages
            assert s.step(0.1, 0.1) == ERROR and "illegal call in state Error" in s.messages[-1]
        finally:
            s.close()
