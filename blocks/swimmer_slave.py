"""The slave logic of every n-link swimmer block (Swimmer, Swimmer4, Swimmer5), written once.

A block script declares `class SwimmerN(Fmi2Slave):` (pythonfmu finds the class by that literal
pattern, so it cannot name a base class of ours) and decorates it with `@chain_swimmer(n_links)`,
which installs the methods of `_SwimmerMethods` on it. Variables, in the order they are registered
(their value references): the mass parameter(s), k, ell, d, fluid parameters, water, the input u,
then phi1..phi(n-1), theta_o, vx, vy, x, y, theta1..thetan.

The paper's 3-link `Swimmer` keeps one mass per link (m1, m2, m3: Fig. 6 perturbs them); the longer
chains take the total mass m, split evenly over the links.
"""

import abc
import math
import pickle
import sys
from dataclasses import dataclass

from chain_dynamics import ChainParameters, LinkChain, Rk4Integrator
from pythonfmu import Boolean, DefaultExperiment, Fmi2Causality, Fmi2Initial, Fmi2Slave, Fmi2Variability, Real
from pythonfmu.enums import Fmi2Status
from pythonfmu_block_support import get_real_by_name, refuse, register_parameters, set_real_by_name

_NOMINAL = ChainParameters()
# FMU parameter -> (ChainParameters field, default, description with unit), after the masses
_SHARED_PARAMETERS = {
    "k": ("stiffness", _NOMINAL.stiffness, "stiffness of each joint spring [N.m/rad]"),
    "ell": ("length", _NOMINAL.length, "whole body length; each link is ell/{n} long [m]"),
    "d": ("width", _NOMINAL.width, "link width [m]"),
    "rho": ("rho", _NOMINAL.rho, "fluid density [kg/m3]"),
    "mu": ("mu", _NOMINAL.mu, "fluid viscosity [kg/(m.s)]"),
    "cT": ("c_T", _NOMINAL.c_T, "tangential drag coefficient [1]"),
    "cN": ("c_N", _NOMINAL.c_N, "normal drag coefficient [1]"),
    "vn_bar": ("vn_bar", _NOMINAL.vn_bar, "RMS normal velocity of the links in the fluid model [m/s]"),
}
TOTAL_MASS = sum(_NOMINAL.masses)
# pythonfmu 0.7 finds the class on every instantiation by executing the script again with the
# module's dict as globals, then Py_DECREFs that dict although PyModule_GetDict lent it: each instance
# steals one reference. A script whose own functions hold references survives a while (each run leaks
# a class full of them); ours defines none, so its module dict would be freed at the first instance
# and the next one finds "module has no attribute 'Swimmer'". One reference kept per execution of the
# script balances the one taken.
_SCRIPT_GLOBALS_KEPT: list[dict] = []


@dataclass(frozen=True)
class SwimmerLayout:
    """The variables of an n-link swimmer block."""

    n_links: int
    per_link_masses: bool  # True: parameters m1..mn; False: total mass m, split evenly

    @property
    def real_parameters(self) -> dict[str, tuple[str | None, float, str]]:
        """FMU parameter -> (ChainParameters field or None for a mass, default, description); all must be > 0."""
        n = self.n_links
        if self.per_link_masses:
            masses = {f"m{i}": (None, TOTAL_MASS / n, _mass_description(i, n)) for i in range(1, n + 1)}
        else:
            masses = {"m": (None, TOTAL_MASS, f"total mass, split evenly over the {n} links [kg]")}
        return masses | {name: (field, default, text.format(n=n))
                         for name, (field, default, text) in _SHARED_PARAMETERS.items()}

    @property
    def parameter_names(self) -> tuple[str, ...]:
        return (*self.real_parameters, "water")

    @property
    def outputs(self) -> tuple[tuple[str, str], ...]:
        """(name, description), in the order `_publish` sets them."""
        n = self.n_links
        joints = tuple((f"phi{i}", f"joint-{i} angle theta{i} - theta{i + 1} [rad]") for i in range(1, n))
        body = (("theta_o", "mean link angle, the body orientation [rad]"),
                ("vx", "velocity of the centre of mass along x (swimming is towards -x) [m/s]"),
                ("vy", "velocity of the centre of mass along y [m/s]"),
                ("x", "x position of the centre of mass [m]"),
                ("y", "y position of the centre of mass [m]"))
        links = tuple((f"theta{i}", _angle_description(i, n)) for i in range(1, n + 1))
        return joints + body + links

    def masses(self, values: dict[str, float]) -> tuple[float, ...]:
        if self.per_link_masses:
            return tuple(float(values[f"m{i}"]) for i in range(1, self.n_links + 1))
        return (float(values["m"]) / self.n_links,) * self.n_links


def _mass_description(i: int, n: int) -> str:
    role = ", the head with the actuated joint" if i == 1 else ", the tail" if i == n else ""
    return f"mass of link {i}{role} [kg]"


def _angle_description(i: int, n: int) -> str:
    role = " (head)" if i == 1 else " (tail)" if i == n else ""
    return f"angle of link {i}{role} to the x axis [rad]"


def chain_swimmer(n_links: int, per_link_masses: bool = False):
    """Class decorator: make the declared `Fmi2Slave` subclass the n-link swimmer block."""
    _SCRIPT_GLOBALS_KEPT.append(sys._getframe(1).f_globals)  # the block script's module dict (see above)
    layout = SwimmerLayout(n_links, per_link_masses)

    def install(cls):
        cls.layout = layout
        cls.description = f"{n_links}-link undulatory swimmer of eq. (1), actuated at joint 1, in water or dry"
        cls.default_experiment = DefaultExperiment(start_time=0.0, stop_time=10.0, step_size=1e-3)
        for name, member in vars(_SwimmerMethods).items():
            if not name.startswith("__") or name == "__init__":
                setattr(cls, name, member)
        cls._publish = _publisher(n_links)
        cls.get_real, cls.set_real = get_real_by_name, set_real_by_name  # every step: by attribute name
        abc.update_abstractmethods(cls)  # do_step is abstract in Fmi2Slave until installed here
        return cls

    return install


def _publisher(n: int):
    """`_publish(slave, state)`: set the outputs from the state [theta (n), theta_dot (n), vx, vy, x, y]
    (phi = C theta), as straight-line code: it runs every step, and a loop over the output names costs
    ~7x more (a fifth of the whole do_step)."""
    theta = [f"x{i}" for i in range(n)]
    lines = ["def _publish(slave, s):", f"    {', '.join(theta)}, = s[:{n}]"]
    lines += [f"    slave.phi{i + 1} = x{i} - x{i + 1}" for i in range(n - 1)]
    lines += [f"    slave.theta_o = ({' + '.join(theta)}) / {n}",
              f"    slave.vx, slave.vy, slave.x, slave.y = s[{2 * n}:]",
              f"    {', '.join(f'slave.theta{i + 1}' for i in range(n))}, = {', '.join(theta)},"]
    namespace: dict = {}
    exec(compile("\n".join(lines) + "\n", f"<outputs of a {n}-link swimmer>", "exec"), namespace)
    return namespace["_publish"]


class _SwimmerMethods:
    """The methods `chain_swimmer` installs; `self.layout` is the block's SwimmerLayout."""

    layout: SwimmerLayout

    def __init__(self, **kwargs):
        Fmi2Slave.__init__(self, **kwargs)
        layout = self.layout
        register_parameters(self, [(name, default, text) for name, (_, default, text)
                                   in layout.real_parameters.items()])
        self.water = _NOMINAL.water
        self.register_variable(Boolean("water", causality=Fmi2Causality.parameter, variability=Fmi2Variability.fixed,
                                       description="true: links in the fluid; false: dry, no drag [1]"))
        self.u = 0.0
        self.register_variable(Real("u", causality=Fmi2Causality.input, variability=Fmi2Variability.continuous,
                                    description="joint-1 torque [N.m]"))
        for name, text in layout.outputs:
            setattr(self, name, 0.0)
            self.register_variable(Real(name, causality=Fmi2Causality.output, variability=Fmi2Variability.continuous,
                                        initial=Fmi2Initial.exact, description=text))
        self._output_names = tuple(name for name, _ in layout.outputs)
        self._params = self._chain = self._advance = self._state = None  # built at initialization

    def _parameters(self):
        """ChainParameters from the FMU parameters; a list of problems instead if a value is bad."""
        table = self.layout.real_parameters
        values = {name: getattr(self, name) for name in table}
        problems = [f"{name} must be finite and > 0, got {value!r}" for name, value in values.items()
                    if not (math.isfinite(value) and value > 0)]
        if problems:
            return problems
        fields = {field: float(values[name]) for name, (field, _, _) in table.items() if field}
        return ChainParameters(masses=self.layout.masses(values), water=bool(self.water), **fields)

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
        parameters = tuple(getattr(self, name) for name in self.layout.parameter_names)
        outputs = tuple(getattr(self, name) for name in self._output_names)
        return (parameters, self._params, self._state, self.u, outputs)

    def _set_fmu_state(self, saved):
        parameters, params, state, self.u, outputs = saved
        for name, value in zip(self.layout.parameter_names, parameters, strict=True):
            setattr(self, name, value)
        if params is None:  # saved before initialization
            self._params = self._chain = self._advance = None
        elif params != self._params:  # saved by another instance (deserialized)
            self._build(params)
        self._state = state
        for name, value in zip(self._output_names, outputs, strict=True):
            setattr(self, name, value)

    _fmu_state_to_bytes = staticmethod(pickle.dumps)  # serialize: the same tuple, pickled
    _fmu_state_from_bytes = staticmethod(pickle.loads)
