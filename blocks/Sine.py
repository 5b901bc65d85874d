"""Sine source as Modelica.Blocks.Sources.Sine:
y = offset + (t < startTime ? 0 : amplitude * sin(2 pi f (t - startTime) + phase)).

Defaults drive the swimmer as in Fig. 2: 30 uN*m at 2 Hz.
"""

import math
import pickle

from pythonfmu import DefaultExperiment, Fmi2Causality, Fmi2Initial, Fmi2Slave, Fmi2Variability, Real
from pythonfmu_block_support import get_real_by_name, refuse, register_parameters, set_real_by_name

PARAMETERS = (  # name, default, description with unit
    ("amplitude", 3e-5, "amplitude of the sine, in the unit of y (N.m to drive the swimmer)"),
    ("f", 2.0, "frequency [Hz]"),
    ("phase", 0.0, "phase at t = startTime [rad]"),
    ("offset", 0.0, "offset added to the output, in the unit of y"),
    ("startTime", 0.0, "output is the offset before this time [s]"),
)


class Sine(Fmi2Slave):
    description = "Sine source y = offset + amplitude*sin(2*pi*f*(t - startTime) + phase) after startTime"
    direct_feedthrough = {}  # no inputs; orchestrator.build writes it as the outputs' dependencies
    bounds = {"f": (0.0, None)}  # FMI min/max, checked before a run starts
    default_experiment = DefaultExperiment(start_time=0.0, stop_time=1.0, step_size=1e-3)
    get_real, set_real = get_real_by_name, set_real_by_name  # every step: by attribute name

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        register_parameters(self, PARAMETERS)
        self.y = 0.0
        self.register_variable(Real("y", causality=Fmi2Causality.output, variability=Fmi2Variability.continuous,
                                    initial=Fmi2Initial.exact, description="sine output (no unit declared)"))
        self._start_time = 0.0
        self._omega = 2.0 * math.pi * self.f

    def setup_experiment(self, start_time, stop_time=None, tolerance=None):
        self._start_time = start_time

    def exit_initialization_mode(self):
        problems = [f"{name} must be finite, got {getattr(self, name)!r}" for name, _, _ in PARAMETERS
                    if not math.isfinite(getattr(self, name))]
        if problems:
            refuse(self, problems)
        self._omega = 2.0 * math.pi * self.f
        self.y = self._value(self._start_time)

    def _value(self, t):
        if t < self.startTime:
            return self.offset
        return self.offset + self.amplitude * math.sin(self._omega * (t - self.startTime) + self.phase)

    def do_step(self, current_time, step_size):
        self.y = self._value(current_time + step_size)
        return True

    # The whole state is the output and the parameters (pickled; the default JSON state would do too).
    def _get_fmu_state(self):
        return (self.y, self.amplitude, self.f, self.phase, self.offset, self.startTime, self._omega)

    def _set_fmu_state(self, state):
        self.y, self.amplitude, self.f, self.phase, self.offset, self.startTime, self._omega = state

    _fmu_state_to_bytes = staticmethod(pickle.dumps)  # serialize: the same tuple, pickled
    _fmu_state_from_bytes = staticmethod(pickle.loads)
