"""The 3-link swimmer of eq. (1): joint-1 torque u (N*m) in, joint and link angles, velocity and
position of the centre of mass out. Starts at rest and straight.

The model is `LinkChain` (built at initialization from the parameters); `Rk4Integrator` substeps
each communication step (<= 1 ms), so any step size is integrated accurately.
"""

import math
import pickle

from chain_dynamics import ChainParameters, LinkChain, Rk4Integrator
from pythonfmu import Boolean, DefaultExperiment, Fmi2Causality, Fmi2Initial, Fmi2Slave, Fmi2Variability, Real
from pythonfmu.enums import Fmi2Status
from pythonfmu_block_support import refuse, register_parameters

_NOMINAL = ChainParameters()
# FMU parameter -> (ChainParameters field, default, description with unit); all must be finite and > 0
REAL_PARAMETERS = {
    "m1": (None, _NOMINAL.masses[0], "mass of link 1, the head with the actuated joint [kg]"),
    "m2": (None, _NOMINAL.masses[1], "mass of link 2 [kg]"),
    "m3": (None, _NOMINAL.masses[2], "mass of link 3, the tail [kg]"),
    "k": ("stiffness", _NOMINAL.stiffness, "stiffness of each joint spring [N.m/rad]"),
    "ell": ("length", _NOMINAL.length, "whole body length; each link is ell/3 long [m]"),
    "d": ("width", _NOMINAL.width, "link width [m]"),
    "rho": ("rho", _NOMINAL.rho, "fluid density [kg/m3]"),
    "mu": ("mu", _NOMINAL.mu, "fluid viscosity [kg/(m.s)]"),
    "cT": ("c_T", _NOMINAL.c_T, "tangential drag coefficient [1]"),
    "cN": ("c_N", _NOMINAL.c_N, "normal drag coefficient [1]"),
    "vn_bar": ("vn_bar", _NOMINAL.vn_bar, "RMS normal velocity of the links in the fluid model [m/s]"),
}
PARAMETER_NAMES = (*REAL_PARAMETERS, "water")
OUTPUTS = (  # in the order _publish sets them
    ("phi1", "joint-1 angle theta1 - theta2 [rad]"),
    ("phi2", "joint-2 angle theta2 - theta3 [rad]"),
    ("theta_o", "mean link angle, the body orientation [rad]"),
    ("vx", "velocity of the centre of mass along x (swimming is towards -x) [m/s]"),
    ("vy", "velocity of the centre of mass along y [m/s]"),
    ("x", "x position of the centre of mass [m]"),
    ("y", "y position of the centre of mass [m]"),
    ("theta1", "angle of link 1 (head) to the x axis [rad]"),
    ("theta2", "angle of link 2 to the x axis [rad]"),
    ("theta3", "angle of link 3 (tail) to the x axis [rad]"),
)


class Swimmer(Fmi2Slave):
    description = "3-link undulatory swimmer of eq. (1), actuated at joint 1, in water or dry"
    direct_feedthrough = {}  # every output is a function of the state (written by orchestrator.build)
    default_experiment = DefaultExperiment(start_time=0.0, stop_time=10.0, step_size=1e-3)

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        register_parameters(self, [(name, default, text) for name, (_, default, text) in REAL_PARAMETERS.items()])
        self.water = _NOMINAL.water
        self.register_variable(Boolean("water", causality=Fmi2Causality.parameter, variability=Fmi2Variability.fixed,
                                       description="true: links in the fluid; false: dry, no drag [1]"))
        self.u = 0.0
        self.register_variable(Real("u", causality=Fmi2Causality.input, variability=Fmi2Variability.continuous,
                                    description="joint-1 torque [N.m]"))
        for name, text in OUTPUTS:
            setattr(self, name, 0.0)
            self.register_variable(Real(name, causality=Fmi2Causality.output, variability=Fmi2Variability.continuous,
                                        initial=Fmi2Initial.exact, description=text))
        self._params = self._chain = self._advance = self._state = None  # built at initialization

    def _parameters(self):
        """ChainParameters from the FMU parameters; a list of problems instead if a value is bad."""
        problems = []
        for name in REAL_PARAMETERS:
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                problems.append(f"{name} must be finite and > 0, got {value!r}")
        if problems:
            return problems
        fields = {field: float(getattr(self, name)) for name, (field, _, _) in REAL_PARAMETERS.items() if field}
        return ChainParameters(masses=(float(self.m1), float(self.m2), float(self.m3)), water=bool(self.water),
                               **fields)

    def _build(self, params):
        self._params = params
        self._chain = LinkChain(params)
        self._advance = Rk4Integrator(self._chain).advance_values  # on tuples of floats

    def exit_initialization_mode(self):
        params = self._parameters()
        problems = params if isinstance(params, list) else params.problems()
        if problems:
            refuse(self, problems)
        self._build(params)
        self._state = tuple(self._chain.rest_state().tolist())
        self._publish(self._state)

    def _publish(self, s):
        """Set the outputs from the state [theta1..3, theta_dot1..3, vx, vy, x, y] (C theta = phi)."""
        th1, th2, th3, _, _, _, self.vx, self.vy, self.x, self.y = s
        self.phi1 = th1 - th2
        self.phi2 = th2 - th3
        self.theta_o = (th1 + th2 + th3) / 3.0
        self.theta1, self.theta2, self.theta3 = th1, th2, th3

    def do_step(self, current_time, step_size):
        state = self._advance(self._state, self.u, step_size)
        if not math.isfinite(sum(state)):
            self.log(f"{self.instance_name}: state not finite at t = {current_time + step_size} s", Fmi2Status.discard)
            return False
        self._state = state
        self._publish(state)
        return True

    # Whole state: parameters, the state (an immutable tuple), input and outputs.
    def _get_fmu_state(self):
        parameters = tuple(getattr(self, name) for name in PARAMETER_NAMES)
        return (parameters, self._params, self._state, self.u, tuple(getattr(self, name) for name, _ in OUTPUTS))

    def _set_fmu_state(self, saved):
        parameters, params, state, self.u, outputs = saved
        for name, value in zip(PARAMETER_NAMES, parameters, strict=True):
            setattr(self, name, value)
        if params is None:  # saved before initialization
            self._params = self._chain = self._advance = None
        elif params != self._params:  # saved by another instance (deserialized)
            self._build(params)
        self._state = state
        for (name, _), value in zip(OUTPUTS, outputs, strict=True):
            setattr(self, name, value)

    _fmu_state_to_bytes = staticmethod(pickle.dumps)  # serialize: the same tuple, pickled
    _fmu_state_from_bytes = staticmethod(pickle.loads)
