"""Minimum-time rest-to-rest moves of the flexible link, planned as linear programs.

The arm's model at the loop's period h (zero-order hold, the modes the controller's config
knows: ``verify.truth_modes``) is linear, ``x_{k+1} = Ad x_k + Bd u_k``, so the state after N
periods is linear in the N torques::

    x_N = Ad^N x_0 + sum_k Ad^(N-1-k) Bd u_k .

Ending at rest on the target is a set of 2 (modes + 1) equalities in the torques, the torque
limit (with a margin, so that the feedback keeps authority) a box, an optional rate limit a
band: the move is feasible in N periods exactly when a linear program is, and feasibility is
monotone in N (a feasible move with one more period starts with a period of zero torque), so
the minimum time is found by bisection between the rigid body's bang-bang time (a lower bound:
the rigid coordinate's equations alone need it) and a feasible horizon. At the minimum horizon
the move is then solved once more for the least total variation of the torque, so that the
feedforward the controller takes has no needless switching.

A *robust* plan also ends with its vibration within a tolerance on other truths (frequencies
scaled, as :meth:`~flexlink_control.core.model.ModalData.with_frequency_scale` does, or other
models by label: a payload range); the rigid end is the nominal one (a different inertia ends
elsewhere, which the feedback corrects).

Solver: scipy's HiGHS, its interior-point method with crossover
(``scipy.optimize.linprog(method="highs-ipm")``): the same plans as HiGHS's default choice (the
dual simplex here) to 1e-11 N m, 2-3 times faster on nominal and frequency-robust plans and 27
times on a plan robust to two payloads, where the simplex took 21 s. A horizon of 0.8 s at 1 kHz is
800 variables and 12 equalities: the bisection takes well under a second. An LP rather than a
shooting method or a switching-time parametrisation because the problem *is* linear and convex per
horizon: no initial guess, no local optima, an infeasibility certificate for every horizon below
the minimum.
"""

from flexlink_control.core.planning.lp import (
    plan_for,
    plan_move,
    residual_vibration,
)
from flexlink_control.core.planning.plan import PLAN_FORMAT, Plan, PlanError, load_plan
from flexlink_control.core.planning.reference import MoveSequence, PlannedReference

__all__ = [
    "Plan",
    "PlanError",
    "PlannedReference",
    "MoveSequence",
    "plan_move",
    "plan_for",
    "load_plan",
    "PLAN_FORMAT",
    "residual_vibration",
]
