"""The FMI 2.0 interface of the C conformance FMUs (tests/fixtures/c_fmus), call by call through
fmpy's FMU2Slave: the state machine (an illegal call is an fmi2Error, logged, after which only
fmi2Reset, fmi2SetFMUstate or fmi2FreeInstance help), value checks, and FMU states that restore and
serialize bit-identically or are refused as the capability flags say."""

from __future__ import annotations

import math

import pytest
from fmpy import read_model_description

from tests.fixtures.c_fmus.build import fmu_names
from tests.fixtures.c_fmus.host import Slave, status_of

OK, ERROR = 0, 3



# ---- the state machine ----------------------------------------------------------------------------
ILLEGAL = {  # stage, the call, what the FMU logs
    "step before init": ("instantiated", lambda s: s.fmu.doStep(0.0, 0.1), "fmi2DoStep: illegal call in state Inst"),
    "get before init": ("instantiated", lambda s: s.fmu.getReal([1]), "fmi2GetReal: illegal call in state Inst"),
    "setup twice": ("stepping", lambda s: s.fmu.setupExperiment(), "fmi2SetupExperiment: illegal call in state Step"),
    "exit init twice": ("stepping", lambda s: s.fmu.exitInitializationMode(), "illegal call in state StepComplete"),
    "set an output": ("stepping", lambda s: s.set(y=1.0), "y (causality output) cannot be set"),
    "unknown reference": ("stepping", lambda s: s.fmu.getReal([99]), "no variable has value reference 99"),
    "wrong type": ("stepping", lambda s: s.fmu.getInteger([0]), "u (value reference 0) is a Real variable"),
    "cancel": ("stepping", lambda s: s.fmu.cancelStep(), "fmi2CancelStep: illegal call in state StepComplete"),
    "negative step": ("stepping", lambda s: s.fmu.doStep(0.0, -0.1), "step size > 0"),
    "past stop time": ("stepping", lambda s: s.fmu.doStep(0.95, 0.1), "passes stopTime 1"),
    "directional derivative": ("stepping", lambda s: s.fmu.getDirectionalDerivative([1], [0], [1.0]),
                               "providesDirectionalDerivative"),
    "input derivatives": ("stepping", lambda s: s.fmu.setRealInputDerivatives([0], [1], [1.0]),
                          "canInterpolateInputs"),
    "output derivatives": ("stepping", lambda s: s.fmu.getRealOutputDerivatives([1], [1]),
                           "maxOutputDerivativeOrder"),
    "log category": ("stepping", lambda s: s.fmu.setDebugLogging(True, ["logNothing"]),
                     'unknown log category "logNothing"'),
    "step after terminate": ("terminated", lambda s: s.fmu.doStep(0.0, 0.1), "illegal call in state Terminated"),
}


@pytest.mark.parametrize("case", ILLEGAL)
def test_illegal_call_is_an_error_that_only_reset_clears(c_fmus, case):
    stage, call, message = ILLEGAL[case]
    with Slave(c_fmus["Feedthrough"]) as s:
        if stage != "instantiated":
            s.initialize(stop=1.0, k=0.5, c=1.0)
        if stage == "terminated":
            s.fmu.terminate()
        assert status_of(call, s) == ERROR
        assert any(message in m for m in s.messages), s.messages
        assert s.step(0.0, 0.1) == ERROR and "illegal call in state Error" in s.messages[-1]  # FMI 2.0, 2.1.3
        s.fmu.reset()
        s.initialize(u=2.0)
        assert s.get("y") == 2.0  # the start values again: k = 1, c = 0


# ---- values -------------------------------------------------------------------------------------
@pytest.mark.parametrize("name, value, message", [
    ("int_param", 11, "int_param = 11 is outside its range [0, 10]"),
    ("real_param", -10.5, "real_param = -10.5 is outside its range [-10, 10]"),
    ("enum_in", 4, "4 is not an item of enum_in's enumeration (1..3)"),
    ("string_out", "x", "string_out (causality output) cannot be set"),
])
def test_types_pass_through_refuses_values_out_of_range(c_fmus, name, value, message):
    with Slave(c_fmus["TypesPassThrough"]) as s:
        s.fmu.setupExperiment()
        assert status_of(s.set, **{name: value}) == ERROR
        assert message in s.messages[-1]


def test_fixed_parameter_cannot_change_while_stepping(c_fmus):
    with Slave(c_fmus["TypesPassThrough"]) as s:
        s.initialize()
        assert status_of(s.set, int_param=4) == ERROR
        assert "int_param (causality parameter, not tunable) cannot be set in state StepComplete" in s.messages[-1]


def test_outputs_with_initial_exact_are_set_until_initialization_ends(c_fmus):
    with Slave(c_fmus["Accumulator"]) as s:
        s.fmu.setupExperiment()
        s.set(x=3.0, n=10)  # Instantiated
        s.fmu.enterInitializationMode()
        s.set(x=4.0)
        s.fmu.exitInitializationMode()
        assert (s.get("x"), s.get("n")) == (4.0, 10)
        assert status_of(s.set, x=5.0) == ERROR
        assert "x (causality output) cannot be set in state StepComplete" in s.messages[-1]
    for name in ("du", "two"):  # a local with initial="calculated", a constant
        with Slave(c_fmus["Accumulator"]) as s:
            s.fmu.setupExperiment()
            assert status_of(s.set, **{name: 1.0}) == ERROR and f"{name} (causality" in s.messages[-1]


# ---- FMU states ---------------------------------------------------------------------------------
STATEFUL = [n for n in fmu_names() if n != "LinearSystemNoState"]
START = {"LinearSystem": {"x_start": 1.0, "u": 0.5}, "Feedthrough": {"u": 1.0, "c": 0.5}, "ResourceReader": {"u": 1.0},
         "TypesPassThrough": {"string_in": "kept", "int_in": 4}, "Units": {"torque": 1.5, "angle_in": 2.0}}


@pytest.mark.parametrize("name", STATEFUL)
def test_fmu_state_restores_and_serializes_bit_identically(c_fmus, name):
    md = read_model_description(str(c_fmus[name]))
    h = float(md.defaultExperiment.stepSize)
    outputs = [v.name for v in md.modelVariables if v.causality == "output"]

    def run(s: Slave, k0: int) -> list:  # three steps from k0 h: statuses and every output
        return [(s.step(k * h, h), *(s.get(o) for o in outputs)) for k in range(k0, k0 + 3)]

    with Slave(c_fmus[name]) as s:
        s.initialize(**START.get(name, {}))
        k0 = round(0.44 / h)  # BouncingBall's first bounce and Counter's stop_at lie ahead
        assert all(s.step(k * h, h) == OK for k in range(k0))
        state = s.fmu.getFMUstate()
        first = run(s, k0)
        s.fmu.setFMUstate(state)
        assert run(s, k0) == first
        if md.coSimulation.canSerializeFMUstate:
            blob = s.fmu.serializeFMUstate(state)
            with Slave(c_fmus[name]) as fresh:  # into another instance, not even initialized
                fresh.fmu.setFMUstate(fresh.fmu.deSerializeFMUstate(blob))
                assert run(fresh, k0) == first
                assert status_of(fresh.fmu.deSerializeFMUstate, blob[:-1]) == ERROR
        s.fmu.freeFMUstate(state)


def test_linear_system_without_state_refuses_fmu_states(c_fmus):
    md = read_model_description(str(c_fmus["LinearSystemNoState"]))
    assert not md.coSimulation.canGetAndSetFMUstate and not md.coSimulation.canSerializeFMUstate
    with Slave(c_fmus["LinearSystemNoState"]) as s:
        s.initialize(u=1.0)  # a = -1, b = 1, x_start = 0: y = 1 - e^-t
        assert s.step(0.0, 0.5) == OK and s.get("y") == pytest.approx(1 - math.exp(-0.5), rel=1e-14)
        assert status_of(s.fmu.getFMUstate) == ERROR
        assert 'fmi2GetFMUstate: not supported (canGetAndSetFMUstate="false")' in s.messages[-1]


