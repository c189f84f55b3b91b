"""FO-SMC design: sliding surface, functional matrix F, functional observer.

Notation follows the seed paper (Sharma & Janardhanan, section III):

* sliding variable ``sigma = Gamma (x - x_d)``;
* ``F = [F1; F2]`` with ``F1 = -(Gamma B)^-1 (Gamma A + k1 Gamma)`` and ``F2 = Gamma``;
* functional observer ``eta' = N eta + L y + H u``, ``g_hat = G y + D eta``
  estimating ``g = F x`` when (theorem 1, after Darouach 2000)

  1. N is Hurwitz (Schur in discrete time),
  2. ``T A - N T - L C = 0``,
  3. ``H = T B``,
  4. ``F = G C + D T``,
  5. ``v >= rank(F - G C)``.

The observer runs in discrete time at the control rate: ``A`` and ``B`` in the
conditions are then the zero-order-hold matrices ``Ad = exp(A h)`` and
``Bd = int_0^h exp(A s) ds B``.  With ``N`` and ``L`` free, condition 2 is a
Sylvester equation for ``T``; condition 4 then fixes ``[G D] = F [C; T]^+``
and holds exactly when ``F`` lies in the row space of ``[C; T]`` -- always for
order ``v = nstates - outputs`` with ``[C; T]`` invertible.

References
----------
M. Darouach, "Existence and design of functional observers for linear
systems", IEEE Trans. Autom. Control 45(5), 2000, pp. 940-943.
C. Edwards and S. K. Spurgeon, "Sliding Mode Control: Theory and
Applications", Taylor & Francis, 1998 (regular form, ch. 3).
"""

from __future__ import annotations

from flexlink_control.core.design.analysis import (
    DAMPING_GRID,
    GAIN_GRID,
    DampingScan,
    GainScan,
    NoiseGain,
    closed_loop_matrix,
    command_noise_std,
    composite_matrix,
    delay_radii,
    delayed_closed_loop_matrix,
    gain_reduction_scan,
    hub_damping_scan,
    hub_damping_truths,
    noise_gain,
    spectral_radii,
    spectral_radius,
)
from flexlink_control.core.design.existence import (
    DarouachTest,
    darouach_order_q,
    smallest_feasible_order,
)
from flexlink_control.core.design.observer import (
    RESIDUAL_TOL,
    FunctionalObserver,
    Verification,
    observer_from_free,
    rest_state_map,
    verify_observer,
)
from flexlink_control.core.design.surface import (
    SlidingSurface,
    auto_surface_speed,
    disturbance_functional,
    functional_matrix,
    optimal_surface,
    sliding_poles,
    surface_from_poles,
)

__all__ = [
    "SlidingSurface",
    "functional_matrix",
    "disturbance_functional",
    "surface_from_poles",
    "optimal_surface",
    "auto_surface_speed",
    "sliding_poles",
    "FunctionalObserver",
    "Verification",
    "RESIDUAL_TOL",
    "observer_from_free",
    "verify_observer",
    "rest_state_map",
    "DarouachTest",
    "darouach_order_q",
    "smallest_feasible_order",
    "closed_loop_matrix",
    "DAMPING_GRID",
    "DampingScan",
    "hub_damping_scan",
    "hub_damping_truths",
    "delayed_closed_loop_matrix",
    "delay_radii",
    "spectral_radius",
    "spectral_radii",
    "GAIN_GRID",
    "GainScan",
    "gain_reduction_scan",
    "NoiseGain",
    "command_noise_std",
    "noise_gain",
    "composite_matrix",
]
