"""The paper's 3-link swimmer of eq. (1): joint-1 torque u (N*m) in, joint and link angles, velocity
and position of the centre of mass out. Starts at rest and straight. One mass parameter per link
(m1, m2, m3), as Fig. 6 perturbs them.

The slave logic is `swimmer_slave` (shared with Swimmer4 and Swimmer5): `LinkChain` built at
initialization, `Rk4Integrator` substepping each communication step (<= 1 ms).
"""

from pythonfmu import Fmi2Slave
from swimmer_slave import chain_swimmer


@chain_swimmer(n_links=3, per_link_masses=True)
class Swimmer(Fmi2Slave):
    direct_feedthrough = {}  # every output is a function of the state (written by orchestrator.build)
