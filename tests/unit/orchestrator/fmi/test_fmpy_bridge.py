"""The FMI layer's one reliance on fmpy's private API (FMU2Slave._functions): pinned in
pyproject.toml, and checked here against the installed fmpy so that an upgrade fails loudly."""

import ctypes
import re
import shutil
import tomllib

import fmpy
import pytest
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave

from orchestrator.fmi.fmpy_bridge import RAW_FUNCTIONS, SUPPORTED_FMPY, FmpyChanged, raw_functions
from tests.fixtures.paths import ROOT


def _version(text: str) -> tuple[int, ...]:
    return tuple(int(part) for part in re.findall(r"\d+", text)[:3])


def test_the_pin_in_pyproject_is_the_one_the_bridge_states_and_has_an_upper_bound():
    dependencies = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["dependencies"]
    pins = [d for d in dependencies if re.match(r"fmpy\b", d)]
    assert pins == [f"fmpy{SUPPORTED_FMPY}"]
    lower, upper = re.fullmatch(r">=([\d.]+),<([\d.]+)", SUPPORTED_FMPY).groups()
    assert _version(lower) <= _version(fmpy.__version__) < _version(upper)


@pytest.fixture
def sine_slave(built_fmus):
    fmu = built_fmus["Sine"]
    unzipped = extract(fmu)
    description = read_model_description(fmu)
    slave = FMU2Slave(guid=description.guid, unzipDirectory=unzipped,
                      modelIdentifier=description.coSimulation.modelIdentifier, instanceName="bridge")
    slave.instantiate()
    yield slave, {v.name: v.valueReference for v in description.modelVariables}
    slave.freeInstance()
    shutil.rmtree(unzipped, ignore_errors=True)


def test_every_raw_function_is_a_typed_ctypes_function_that_does_what_fmpys_wrapper_does(sine_slave):
    slave, refs = sine_slave
    functions = raw_functions(slave)
    for name in RAW_FUNCTIONS:
        function = functions[name]
        assert isinstance(function, ctypes._CFuncPtr), name
        assert function.argtypes and function.argtypes[0] is ctypes.c_void_p, name  # the instance comes first
        assert function.restype is ctypes.c_int, name  # fmi2Status
    slave.setupExperiment(startTime=0.0)
    slave.enterInitializationMode()
    slave.setReal([refs["amplitude"], refs["f"]], [2.0, 0.25])
    slave.exitInitializationMode()
    assert functions["fmi2DoStep"](slave.component, 0.0, 1.0, 1) == 0  # fmi2OK, t = 1 s: a quarter period
    refs_array, values = (ctypes.c_uint * 1)(refs["y"]), (ctypes.c_double * 1)()
    assert functions["fmi2GetReal"](slave.component, refs_array, 1, values) == 0
    assert values[0] == pytest.approx(2.0, abs=1e-12) == slave.getReal([refs["y"]])[0]
    slave.terminate()


def test_a_changed_fmpy_is_refused_with_the_supported_range():
    class NotFmpy03:
        pass

    with pytest.raises(FmpyChanged, match=rf"fmpy {re.escape(fmpy.__version__)} does not expose fmi2SetupExperiment.*"
                                          rf"supports fmpy {re.escape(SUPPORTED_FMPY)}"):
        raw_functions(NotFmpy03())
    partial = NotFmpy03()
    partial._functions = {name: None for name in RAW_FUNCTIONS if name != "fmi2DoStep"}
    with pytest.raises(FmpyChanged, match="does not expose fmi2DoStep in"):
        raw_functions(partial)


def test_the_model_exchange_calls_are_all_in_fmpys_loaded_functions(c_fmus, tmp_path):
    """The ME instances bind fmpy's private function dict of FMU2Model / FMU3Model too."""
    from fmpy import extract
    from fmpy.fmi2 import FMU2Model
    from fmpy.fmi3 import FMU3Model

    from orchestrator.fmi.fmpy_bridge import loaded_functions
    from orchestrator.fmi.me_model import ModelCalls2, ModelCalls3
    from orchestrator.fmi.model_description import read_model_info
    from tests.fixtures.paths import SHARED

    cases = [(c_fmus["LinearSystemME"], FMU2Model, ModelCalls2)]
    if (dahlquist := SHARED / "reference-fmus-3" / "Dahlquist.fmu").is_file():
        cases.append((dahlquist, FMU3Model, ModelCalls3))
    for fmu, model_class, calls in cases:
        model = read_model_info(fmu)
        unzipped = extract(str(fmu), unzipdir=str(tmp_path / fmu.stem))
        loaded = model_class(guid=model.guid, unzipDirectory=unzipped, modelIdentifier=model.me.model_identifier,
                             instanceName="probe")
        try:
            assert set(loaded_functions(loaded, calls.FUNCTIONS, model_class.__name__)) >= set(calls.FUNCTIONS)
        finally:
            loaded.freeLibrary()
