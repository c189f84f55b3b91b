"""Assumed-modes model of a single-link flexible manipulator.

The link is an Euler-Bernoulli beam clamped to a hub of inertia ``J0`` and
carrying a payload of mass ``m_p`` and inertia ``J_p`` at its tip.  Its
eigenfunctions satisfy ``phi'''' = beta^4 phi`` with ``omega^2 = beta^4 EI/rho``
and the boundary conditions of Sharma & Janardhanan (the seed paper, eq. 2 and
its characteristic equation):

* ``phi(0) = 0``
* ``EI phi''(0) + J0 omega^2 phi'(0) = 0``
* ``EI phi''(l) - J_p omega^2 phi'(l) = 0``
* ``EI phi'''(l) + m_p omega^2 phi(l) = 0``

The mode shapes are written in the well-conditioned basis
``sin(bx), cos(bx), exp(-bx), exp(b(x-l))`` so that modes up to n = 20 and
beyond are computed without the catastrophic cancellation of
``sinh``/``cosh``.  The roots are bracketed by sign changes of the
row-normalised boundary-condition determinant on a fine grid and refined with
Brent's method; the count is checked against the number requested.

Beside the modes (``modal``, ``physics``, ``statespace``): what the command drives
(``actuator``), the deflected link as points for markers and animations (``beam``) and the
paper's numbers (``paper``). The bottom of the core's packages: it imports only the base helpers
(``core/errors.py``, ``core/validation.py``). Nothing in it imports ROS.
"""

from flexlink_control.core.model.modal import (
    TIP_SENSORS,
    ModalData,
    PhysicalParams,
    modal_from_table,
    root_strain_row,
    tip_sensor,
)
from flexlink_control.core.model.physics import (
    characteristic_determinant,
    compute_modes,
    mass_gram,
    mode_shape,
)
from flexlink_control.core.model.statespace import StateSpace, state_space, zoh

__all__ = [
    "PhysicalParams",
    "ModalData",
    "StateSpace",
    "characteristic_determinant",
    "compute_modes",
    "modal_from_table",
    "state_space",
    "root_strain_row",
    "TIP_SENSORS",
    "tip_sensor",
    "mass_gram",
    "mode_shape",
    "zoh",
]
