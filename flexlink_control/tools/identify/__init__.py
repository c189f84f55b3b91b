"""Identify the table model of an arm from a recording of its torque and both angles.

The model (the package's ``model.source: table``,
:func:`~flexlink_control.core.model.state_space`):

    theta_c / u = 1 / (J s^2) + sum_i phi_i'(0)^2          / (s^2 + 2 zeta_i omega_i s + omega_i^2)
    theta_t / u = 1 / (J s^2) + sum_i phi_i'(0) phi_i(l)/l / (s^2 + 2 zeta_i omega_i s + omega_i^2)

with ``phi_i'(0) > 0``, the rigid mode and ``n`` flexible ones, the torque held over each sample.

Two steps, each a library's work:

1. **Subspace identification** (``nfoursid``: N4SID / PO-MOESP, Van Overschee and De Moor 1994)
   of the decimated data gives the modes' frequencies and damping as a starting point. Decimation
   (``scipy.signal.decimate``, the same anti-alias filter on torque and angles, so the relation
   between them is kept) puts the excited band near the decimated Nyquist frequency.
2. **Output-error fit with variable projection** (Golub and Pereyra 1973) at the full rate: for
   given (omega_i, zeta_i) every other parameter enters linearly — 1/J, the residues
   phi'(0)^2 and phi'(0) phi(l)/l, a residual flexibility (the static compliance of modes above
   the fitted ones, a term D u_{k-1} per output), and the free response of an unknown initial
   state — so a linear least-squares problem eliminates them and
   ``scipy.optimize.least_squares`` searches (log omega_i, log zeta_i) only. The regressors are
   the exact zero-order-hold responses (``scipy.signal.cont2discrete``, ``lfilter``). An
   output-error fit with a measured torque is consistent on closed-loop data when the noise is
   white and the torque of sample k depends on measurements up to k (the collocated PD of the
   excitation does not need to be known).

Modes above the requested ones but inside the excited band are fitted too (``extra_modes``), so
that they do not bias the requested ones; those the record determines are kept apart
(``Identification.above``) for the arm's model, which a planned move and a prediction need.
Standard errors come from the
Jacobian of the full problem at the optimum (``sigma^2 (J^T J)^-1``, delta method for J, phi'(0)
and phi(l)); they hold for white measurement noise and a correct model order.

Nothing here imports ROS.
"""

from flexlink_control.tools.identify.band import excited_band
from flexlink_control.tools.identify.recording import (
    Gaps,
    IdentificationError,
    Recording,
    describe_gaps,
    find_gaps,
    quantum,
    record_excitation,
    white_noise_std,
)
from flexlink_control.tools.identify.result import Identification
from flexlink_control.tools.identify.run import identify

__all__ = [
    "IdentificationError",
    "Recording",
    "Gaps",
    "find_gaps",
    "describe_gaps",
    "record_excitation",
    "Identification",
    "identify",
    "excited_band",
    "quantum",
    "white_noise_std",
]
