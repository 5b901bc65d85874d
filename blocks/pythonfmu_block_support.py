"""What every pythonfmu block of this project needs: fixed Real parameters, refusing bad parameter
values at initialization, and Real values read and written by attribute name.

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


# fmi2GetReal/fmi2SetReal by attribute name, for a block's class body (`get_real = get_real_by_name`):
# pythonfmu's own go through a lambda and an isinstance check per variable, half the Python time of
# a call, and these calls come every step. Every variable of our blocks is a plain attribute of the
# slave (no dotted names, no custom getters), so the name is all that is needed.
def get_real_by_name(slave, vrs):
    try:
        names = slave._real_getters
    except AttributeError:  # the first call: every variable is registered by now
        names = _real_names(slave, "_real_getters")
    values = []
    try:
        for vr in vrs:
            values.append(getattr(slave, names[vr]))
    except KeyError as missing:
        raise TypeError(f"Variable with valueReference={missing.args[0]} is not of type Real!") from None
    return values


def set_real_by_name(slave, vrs, values):
    try:
        names = slave._real_setters
    except AttributeError:
        names = _real_names(slave, "_real_setters")
    try:
        for vr, value in zip(vrs, values):
            setattr(slave, names[vr], value)
    except KeyError as missing:
        raise TypeError(f"Variable with valueReference={missing.args[0]} is not a settable Real!") from None


def _real_names(slave, key: str) -> dict[int, str]:
    """value reference -> attribute name of the Real variables (those with a setter, for setting)."""
    names = {vr: var.local_name for vr, var in slave.vars.items()
             if isinstance(var, Real) and (key == "_real_getters" or var.setter is not None)}
    setattr(slave, key, names)
    return names
