"""First-order lag W(s) = k/(1 + T s) as Modelica.Blocks.Continuous.FirstOrder.

The input is held over each communication step, so `lag_advance` (the exact zero-order-hold
discretisation) makes the output exact for any step size. Defaults: the paper's W(s) of section 4,
k = sqrt(2), T = 1/(7 pi) s (corner at 3.5 Hz).
"""

import math
import pickle

from lag_filter import lag_advance, lag_problems
from pythonfmu import DefaultExperiment, Fmi2Causality, Fmi2Initial, Fmi2Slave, Fmi2Variability, Real
from pythonfmu.enums import Fmi2Status
from pythonfmu_block_support import get_real_by_name, refuse, register_parameters, set_real_by_name

PARAMETERS = (  # name, default, description with unit
    ("k", math.sqrt(2.0), "static gain [1] (unit of y per unit of u)"),
    ("T", 1.0 / (7.0 * math.pi), "time constant [s]"),
    ("y_start", 0.0, "output at the start time, in the unit of y"),
)


class FirstOrder(Fmi2Slave):
    description = "First-order lag y = k/(1 + T s) u, exact for a held input and any step size"
    direct_feedthrough = {}  # y is the filter state: no direct feedthrough (written by orchestrator.build)
    bounds = {"T": (0.0, None)}  # FMI min/max, checked before a run starts
    default_experiment = DefaultExperiment(start_time=0.0, stop_time=1.0, step_size=1e-3)
    get_real, set_real = get_real_by_name, set_real_by_name  # every step: by attribute name

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        register_parameters(self, PARAMETERS)
        self.u = 0.0
        self.register_variable(Real("u", causality=Fmi2Causality.input, variability=Fmi2Variability.continuous,
                                    description="input, held over each step (no unit)"))
        self.y = self.y_start
        self.register_variable(Real("y", causality=Fmi2Causality.output, variability=Fmi2Variability.continuous,
                                    initial=Fmi2Initial.exact, description="lagged output (no unit)"))

    def exit_initialization_mode(self):
        problems = lag_problems(self.k, self.T, self.y_start)
        if problems:
            refuse(self, problems)
        self.y = self.y_start

    def do_step(self, current_time, step_size):
        y = lag_advance(self.y, self.u, self.k, self.T, step_size)
        if not math.isfinite(y):
            self.log(f"{self.instance_name}: output not finite at t = {current_time + step_size} s", Fmi2Status.discard)
            return False
        self.y = y
        return True

    # Whole state: output (the filter state), input and parameters; pickled.
    def _get_fmu_state(self):
        return (self.y, self.u, self.k, self.T, self.y_start)

    def _set_fmu_state(self, state):
        self.y, self.u, self.k, self.T, self.y_start = state

    _fmu_state_to_bytes = staticmethod(pickle.dumps)  # serialize: the same tuple, pickled
    _fmu_state_from_bytes = staticmethod(pickle.loads)
