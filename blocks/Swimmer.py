"""The paper's 3-link swimmer of eq. (1): joint-1 torque u (N*m) in, joint and link angles, velocity
and position of the centre of mass out. Starts at rest and straight. One mass parameter per link
(m1, m2, m3), as Fig. 6 perturbs them.

The slave logic is `swimmer_slave` (shared with Swimmer4 and Swimmer5): `LinkChain` built at
initialization, `Rk4Integrator` substepping each communication step (<= 0.2 / its fastest rate, at most 5 ms).
"""

from pythonfmu import Fmi2Slave
from swimmer_slave import chain_swimmer


@chain_swimmer(n_links=3, per_link_masses=True)
class Swimmer(Fmi2Slave):
    direct_feedthrough = {}  # every output is a function of the state (written by orchestrator.build)
    # FMI min/max, checked before a run: no negative mass, length, stiffness or fluid property
    bounds = {"m1": (0.0, None), "m2": (0.0, None), "m3": (0.0, None),
              "k": (0.0, None), "ell": (0.0, None), "d": (0.0, None), "rho": (0.0, None), "mu": (0.0, None),
              "cT": (0.0, None), "cN": (0.0, None), "vn_bar": (0.0, None)}
