"""The seed paper's data, in one place (docs/paper.md says where the printed numbers are wrong).

Sharma & Janardhanan, "Functional observer based sliding mode control of a single-link
flexible manipulator".

The parameter schema's defaults, the plant's default initial state and the tests' references
are these values; the tests that check them against the paper cite the table they come from.
"""

from __future__ import annotations

import math

__all__ = ["PHYSICAL", "TABLE1", "TABLE2", "X0", "U_MAX", "TARGET", "J"]

#: Table 1, the link's physical parameters (SI units) and the modal damping ratio.
PHYSICAL = dict(rho=0.5, length=1.0, EI=1.0, J0=0.002, m_p=0.0, J_p=0.0, zeta=0.05)

#: Table 1, the modal values as printed (omega_5 = 286.84 is a typo for 286.44; the mode-shape
#: values do not follow from the model: docs/paper.md).
TABLE1 = dict(
    omega=[20.53, 55.88, 101.36, 177.66, 286.84],
    phi_prime_0=[32.8184, 10.4096, 6.1588, 3.8529, 2.4422],
    phi_tip=[0.3214, -1.6407, 2.4586, -2.3010, 2.1568],
)

#: Table 2, the sliding surface Gamma and the reaching gains k1 [1/s], k2.
TABLE2 = dict(gamma=[6.3461, 1.8134, 4.1048, 0.8301, -0.0635, -0.1765], k1=67.71, k2=0.001)

#: Section IV, the initial state X(0) = [theta, p_1..p_5, theta', p_1'..p_5'] of the simulation.
X0 = (math.pi / 8, 0.001, 0.002, 0.002, 0.002, 0.001, 0.0, 0.0001, 0.0002, 0.0002, 0.0003, 0.0002)

#: Section IV, the torque limit [N m] and the regulation target [rad].
U_MAX = 0.5
TARGET = math.pi / 4

#: Eq. 1b with Table 1: J = J0 + rho l^3 / 3 (no payload).
J = PHYSICAL["J0"] + PHYSICAL["rho"] * PHYSICAL["length"] ** 3 / 3.0
