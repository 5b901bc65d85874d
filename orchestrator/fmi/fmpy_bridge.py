"""What the FMI layer takes from fmpy beyond its documented API, in one place (FMI 2.0 and 3.0).

fmpy's `FMU2Slave` wraps every FMI function in a Python method that logs and checks; the master's
per-step path calls the bare ctypes functions that fmpy loaded instead (about 1 us a call less).
They live in the private dict `_FMU._functions` (fmpy 0.3.x). The requirement on fmpy has an upper
bound, and tests/unit/orchestrator/fmi/test_fmpy_bridge.py fails loudly if that dict changes.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from typing import Any

SUPPORTED_FMPY = ">=0.3.20,<0.4"  # as in pyproject.toml
RAW_FUNCTIONS = ("fmi2SetupExperiment", "fmi2EnterInitializationMode", "fmi2ExitInitializationMode",
                 "fmi2Terminate", "fmi2DoStep", "fmi2GetReal", "fmi2SetReal", "fmi2GetInteger", "fmi2SetInteger",
                 "fmi2GetBoolean", "fmi2SetBoolean", "fmi2GetString", "fmi2SetString", "fmi2GetBooleanStatus",
                 "fmi2GetRealStatus", "fmi2GetFMUstate", "fmi2SetFMUstate", "fmi2FreeFMUstate",
                 "fmi2SetRealInputDerivatives", "fmi2GetRealOutputDerivatives", "fmi2Reset")


class FmpyChanged(RuntimeError):
    """fmpy no longer holds its loaded functions where this layer expects them."""


def raw_functions(slave: object) -> Mapping[str, Callable[..., Any]]:
    """The bare ctypes functions (argtypes and restype set) that fmpy loaded for `slave`."""
    return loaded_functions(slave, RAW_FUNCTIONS, "FMU2Slave")


def loaded_functions(slave: object, names: tuple[str, ...], kind: str) -> Mapping[str, Callable[..., Any]]:
    functions = getattr(slave, "_functions", None)
    if not isinstance(functions, dict):
        functions = {}
    missing = [name for name in names if name not in functions]
    if missing:
        import fmpy

        raise FmpyChanged(f"fmpy {fmpy.__version__} does not expose {', '.join(missing)} in {kind}._functions; "
                          f"this orchestrator supports fmpy {SUPPORTED_FMPY}")
    return functions


# FMI 3.0: the same private dict on fmpy's FMU3Slave, with the co-simulation calls of fmi3_instance
_VALUE_TYPES3 = ("Float32", "Float64", "Int8", "UInt8", "Int16", "UInt16", "Int32", "UInt32", "Int64", "UInt64",
                 "Boolean", "String", "Binary")
RAW_FUNCTIONS3 = ("fmi3InstantiateCoSimulation", "fmi3FreeInstance", "fmi3EnterInitializationMode",
                  "fmi3ExitInitializationMode", "fmi3EnterEventMode", "fmi3UpdateDiscreteStates", "fmi3EnterStepMode",
                  "fmi3Terminate", "fmi3Reset", "fmi3DoStep", "fmi3GetFMUState", "fmi3SetFMUState",
                  "fmi3FreeFMUState", "fmi3SerializedFMUStateSize", "fmi3SerializeFMUState",
                  "fmi3DeserializeFMUState", "fmi3GetOutputDerivatives") + tuple(
                      f"fmi3{verb}{kind}" for kind in _VALUE_TYPES3 for verb in ("Get", "Set"))


def raw_functions3(slave: object) -> Mapping[str, Callable[..., Any]]:
    """The bare ctypes functions (argtypes and restype set) that fmpy loaded for an FMU3Slave."""
    return loaded_functions(slave, RAW_FUNCTIONS3, "FMU3Slave")
