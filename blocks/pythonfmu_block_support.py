"""What every pythonfmu block of this project needs: fixed Real parameters, and refusing bad
parameter values at initialization.

pythonfmu turns any exception into fmi2Fatal with the host seeing only "unknown error", so each
problem is first logged through the FMI logger. pythonfmu 0.7 also releases the slave instance, its
class and its log queue twice when a call raises (once in PySlaveInstance::handle_py_exception,
again in fmi2FreeInstance), which corrupts the host interpreter and crashes it later in the garbage
collector; one extra reference to each, taken just before raising, balances the second release.
"""

import ctypes

from pythonfmu import Fmi2Causality, Fmi2Variability, Real
from pythonfmu.enums import Fmi2Status

_incref = ctypes.pythonapi.Py_IncRef
_incref.argtypes = [ctypes.py_object]
_incref.restype = None


class ParameterRefused(ValueError):
    """Raised by `refuse`; pythonfmu reports it as fmi2Fatal."""


def refuse(slave, problems: list[str]) -> None:
    """Log each problem (one per bad parameter, naming it) as fmi2Error, then fail the call."""
    for line in problems:
        slave.log(f"{slave.instance_name}: parameter {line}", Fmi2Status.error)
    for obj in (slave, type(slave), slave.log_queue):
        _incref(obj)
    raise ParameterRefused("; ".join(problems))


def register_parameters(slave, parameters) -> None:
    """Fixed Real parameters from (name, default, description with unit) triples."""
    for name, default, description in parameters:
        setattr(slave, name, default)
        slave.register_variable(Real(name, causality=Fmi2Causality.parameter, variability=Fmi2Variability.fixed,
                                     description=description))
