"""Reciprocal inhibition oscillator (RIO) of section 4: sensory input u (rad) -> torque y (N*m).

Its four states (p1, q1, p2, q2) are integrated by `rio_advance` (RK4, substeps well below the
oscillator period) for any communication step; the parameters are those of `RioParameters`.
"""

import math
import pickle

from pythonfmu import DefaultExperiment, Fmi2Causality, Fmi2Initial, Fmi2Slave, Fmi2Variability, Real
from pythonfmu.enums import Fmi2Status
from pythonfmu_block_support import get_real_by_name, refuse, register_parameters, set_real_by_name
from rio_dynamics import RioParameters, rio_advance, rio_output

DESCRIPTIONS = {
    "f_o": "intrinsic frequency of the oscillator [Hz]",
    "mu": "synaptic (mutual inhibition) strength [1]",
    "g": "output gain, |y| <= 2 g [N.m]",
    "h": "sensory feedback gain, its sign sets positive or negative feedback [1/rad]",
    "q1_start": "initial state q1 of neuron 1 [1]",
    "q2_start": "initial state q2 of neuron 2 [1]",
}


class Rio(Fmi2Slave):
    description = "Reciprocal inhibition oscillator: q = f(s)(M tanh(q) + H u), y = G tanh(q)"
    direct_feedthrough = {}  # y comes from the oscillator state only (written by orchestrator.build)
    bounds = {"f_o": (0.0, 1000.0), "mu": (0.0, None)}  # FMI min/max (rio_dynamics.MAX_F_O: the substep cost)
    default_experiment = DefaultExperiment(start_time=0.0, stop_time=1.0, step_size=1e-3)
    get_real, set_real = get_real_by_name, set_real_by_name  # every step: by attribute name

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        defaults = RioParameters()
        register_parameters(self, [(name, getattr(defaults, name), text) for name, text in DESCRIPTIONS.items()])
        self.u = 0.0
        self.register_variable(Real("u", causality=Fmi2Causality.input, variability=Fmi2Variability.continuous,
                                    description="sensory signal, e.g. joint angle phi1 [rad]"))
        self._params = defaults
        self._state = defaults.initial_state()
        self.y = rio_output(self._state, defaults)
        self.register_variable(Real("y", causality=Fmi2Causality.output, variability=Fmi2Variability.continuous,
                                    initial=Fmi2Initial.exact, description="torque G tanh(q) [N.m]"))

    def exit_initialization_mode(self):
        params = RioParameters(**{name: float(getattr(self, name)) for name in DESCRIPTIONS})
        problems = params.problems()
        if problems:
            refuse(self, problems)
        self._params = params
        self._state = params.initial_state()
        self.y = rio_output(self._state, params)

    def do_step(self, current_time, step_size):
        state = rio_advance(self._state, self.u, step_size, self._params)
        if not math.isfinite(sum(state)):
            self.log(f"{self.instance_name}: state not finite at t = {current_time + step_size} s", Fmi2Status.discard)
            return False
        self._state = state
        self.y = rio_output(state, self._params)
        return True

    # Whole state: oscillator states, input, output and parameters (tuples and a frozen dataclass).
    # The parameter values as set (before initialization they may differ from _params).
    def _get_fmu_state(self):
        parameters = tuple(getattr(self, name) for name in DESCRIPTIONS)
        return (parameters, self._params, self._state, self.u, self.y)

    def _set_fmu_state(self, state):
        parameters, self._params, self._state, self.u, self.y = state
        for name, value in zip(DESCRIPTIONS, parameters, strict=True):
            setattr(self, name, value)

    _fmu_state_to_bytes = staticmethod(pickle.dumps)  # serialize: the same tuple, pickled
    _fmu_state_from_bytes = staticmethod(pickle.loads)
