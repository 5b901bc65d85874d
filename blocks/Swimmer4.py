"""A 4-link swimmer of eq. (1), the paper's chain with 4 links: total mass m and length ell split
evenly over the links, the same spring k at every joint, the same fluid model; joint-1 torque u in.

The slave logic is `swimmer_slave` (shared with Swimmer and the other n-link blocks).
"""

from pythonfmu import Fmi2Slave
from swimmer_slave import chain_swimmer


@chain_swimmer(n_links=4)
class Swimmer4(Fmi2Slave):
    direct_feedthrough = {}  # every output is a function of the state (written by orchestrator.build)
    # FMI min/max, checked before a run: no negative mass, length, stiffness or fluid property
    bounds = {"m": (0.0, None), "k": (0.0, None), "ell": (0.0, None), "d": (0.0, None), "rho": (0.0, None),
              "mu": (0.0, None), "cT": (0.0, None), "cN": (0.0, None), "vn_bar": (0.0, None)}
