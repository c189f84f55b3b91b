"""A move for an arm whose frequencies are off the model: the frequency scale estimated from the
move's first samples, and the rest of the move planned for the scaled model.

A minimum-time plan is exact for the model it was made on and leaves the arm vibrating when the
frequencies are a few per cent off; a plan robust to a range is longer (docs/design.md). Here the
move starts as planned, the torques and the measured deflection of its first samples say which
frequency scale the arm has (:func:`estimate_scale`), and the rest of the move is the
minimum-time move to rest of the scaled model from where the first part left it
(:func:`branch_plan`).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np

from flexlink_control.core.errors import ConfigError
from flexlink_control.core.model.modal import ModalData
from flexlink_control.core.model.statespace import state_space
from flexlink_control.core.planning.lp import _Problem, _shortest_feasible
from flexlink_control.core.planning.plan import Plan, PlanError

__all__ = ["SCALE_GRID", "ScaleEstimate", "branch_plan", "estimate_scale", "fit_costs"]

#: The frequency scales :func:`estimate_scale` compares (0.8 .. 1.2 in steps of 0.02); the
#: estimate is refined between them.
SCALE_GRID = tuple(round(0.8 + 0.02 * i, 4) for i in range(21))


@dataclass(frozen=True)
class ScaleEstimate:
    """What :func:`estimate_scale` found."""

    scale: float  # the estimate (refined between the grid's scales)
    grid: tuple[float, ...]
    costs: np.ndarray  # the least-squares residual [rad^2] at every scale of the grid
    samples: int
    #: the best scale is the grid's first or last: the arm may be further off than it reaches
    at_edge: bool
    #: the periods by which the torques acted late, of those fitted
    delay: int = 0


def _free_rows(ns: int) -> list[int]:
    """The modal coordinates and rates of a state (all but the rigid angle and rate)."""
    nq = ns // 2
    return [j for j in range(ns) if j not in (0, nq)]


def estimate_scale(
    modal: ModalData,
    dt: float,
    theta_c: np.ndarray,
    theta_t: np.ndarray,
    u: np.ndarray,
    grid=SCALE_GRID,
    delays=(0,),
) -> ScaleEstimate:
    """The frequency scale of the arm that fits the measured deflection best.

    For every scale of ``grid``, the model with its frequencies so scaled (``modal``'s shapes
    and damping) is driven by the torques ``u``; its deflection theta_t - theta_c is fitted to
    the measured one by least squares over the initial modal state and a constant torque
    disturbance (variable projection: an arm that did not start at rest, or a steady load, is
    fitted as well). The scale with the least residual is
    refined by a parabola through it and its neighbours.

    Parameters
    ----------
    modal : ModalData
        The model (its frequencies at scale 1).
    dt : float
        The period [s].
    theta_c, theta_t : ndarray, shape (n + 1,)
        The measured hub and tip angles at samples 0..n [rad].
    u : ndarray, shape (n,)
        The torque that acted over periods 0..n-1 [N m].
    grid : sequence of float
        The scales compared (increasing, evenly spaced, at least 3).
    delays : sequence of int
        Periods by which the torques may act late (a transport delay the loop was not told of):
        each is fitted, and the best kept (:attr:`ScaleEstimate.delay`).
    """
    yc, yt, u = (np.asarray(v, dtype=float) for v in (theta_c, theta_t, u))
    n = u.size
    if yc.shape != (n + 1,) or yt.shape != (n + 1,):
        raise ConfigError(f"{n} torques need {n + 1} measurements; got {yc.size}, {yt.size}")
    g = np.asarray(grid, dtype=float)
    if g.size < 3 or np.any(np.diff(g) <= 0.0) or not np.allclose(np.diff(g), g[1] - g[0]):
        raise ConfigError(f"the scale grid must be evenly spaced and increasing; got {list(g)}")
    if n < 10 or not (np.all(np.isfinite(yc)) and np.all(np.isfinite(yt))):
        raise ConfigError(f"an estimate needs at least 10 finite samples; got {n}")
    delays = tuple(delays)
    if not delays or any(not (isinstance(d, int) and 0 <= d < n) for d in delays):
        raise ConfigError(f"the delays fitted must be whole periods 0..{n - 1}; got {delays!r}")
    costs, delay = fit_costs(
        [modal.with_frequency_scale(float(s)) for s in g], dt, yc, yt, u, delays
    )
    m = g.size
    i = int(np.argmin(costs))
    scale = float(g[i])
    if 0 < i < m - 1:
        a, b, c = costs[i - 1], costs[i], costs[i + 1]
        den = a - 2.0 * b + c
        if den > 0.0:
            scale += float(0.5 * (a - c) / den) * float(g[1] - g[0])
    return ScaleEstimate(
        scale=scale,
        grid=tuple(float(v) for v in g),
        costs=costs,
        samples=n,
        at_edge=i in (0, m - 1),
        delay=delay,
    )


def fit_costs(models, dt: float, theta_c, theta_t, u, delays=(0,)) -> tuple[np.ndarray, int]:
    """(the least-squares residual of the measured deflection [rad^2] for every model, the
    delay fitted): :func:`estimate_scale`'s fit, for any models with the same number of modes.

    Parameters
    ----------
    models : sequence of ModalData
        The candidate arms.
    dt : float
        The period [s].
    theta_c, theta_t : ndarray, shape (n + 1,)
        The measured hub and tip angles [rad].
    u : ndarray, shape (n,)
        The torque that acted over periods 0..n-1 [N m].
    delays : sequence of int
        Periods by which the torques may act late; the one with the least residual is kept.
    """
    yc, yt, u = (np.asarray(v, dtype=float) for v in (theta_c, theta_t, u))
    n = u.size
    systems = []
    for md in models:
        ss = state_space(md)
        Ad, Bd = ss.discretize(dt)
        systems.append((Ad, Bd[:, 0], ss.C[1] - ss.C[0]))
    if len({a.shape for a, _, _ in systems}) != 1:
        raise ConfigError("the candidate arms must have the same number of modes")
    A = np.array([a for a, _, _ in systems])  # (m, ns, ns)
    B = np.array([b for _, b, _ in systems])  # (m, ns)
    D = np.array([c for _, _, c in systems])  # (m, ns): the deflection row
    best = None
    for d in delays:
        ud = np.concatenate([np.zeros(d), u[: n - d]]) if d else u
        costs = _costs(A, B, D, yc, yt, ud)
        if best is None or costs.min() < best[1].min():
            best = (d, costs)
    return best[1], best[0]


def _costs(A, B, D, yc, yt, u) -> np.ndarray:
    """The least-squares residual of the deflection at every scale (:func:`estimate_scale`)."""
    m, ns = B.shape
    n = u.size
    x = np.zeros((m, ns))
    x[:, 0] = yc[0]  # the rigid angle; the deflection's own start is fitted
    # the regressors: the free response from a unit of every modal coordinate and rate, and the
    # response to a unit constant torque (the last column)
    Z = np.zeros((m, ns, ns - 1))
    Z[:, :, : ns - 2] = np.eye(ns)[:, _free_rows(ns)]
    forced = np.empty((m, n))
    free = np.empty((m, n, ns - 1))
    for k in range(n):
        x = np.einsum("mij,mj->mi", A, x) + B * u[k]
        Z = np.einsum("mij,mjl->mil", A, Z)
        Z[:, :, -1] += B
        forced[:, k] = np.einsum("mi,mi->m", D, x)
        free[:, k] = np.einsum("mi,mil->ml", D, Z)
    r = (yt[1:] - yc[1:])[None, :] - forced
    costs = np.empty(m)
    for i in range(m):
        coef, *_ = np.linalg.lstsq(free[i], r[i], rcond=None)
        e = r[i] - free[i] @ coef
        costs[i] = float(e @ e)
    return costs


def branch_plan(
    plan: Plan, scale: float | ModalData, n_prefix: int, *, max_horizon: float = 20.0
) -> Plan:
    """The plan's first ``n_prefix`` torques, then the minimum-time move to rest at the target of
    the plan's model with its frequencies scaled by ``scale`` (or of the model ``scale``), from
    the state the first torques leave that model in (at ``plan.u_limit`` and the plan's rate
    limit). The result's model and states are that model's: it ends at rest on the arm it was
    branched for.

    Parameters
    ----------
    plan : Plan
        The planned move (from rest at its start).
    scale : float or ModalData
        The frequency scale of the arm (> 0), or the arm's model (as many modes as the plan's).
    n_prefix : int
        Periods of the plan kept (0 < n_prefix <= the plan's length).
    max_horizon : float
        The longest remainder searched [s].
    """
    if not (isinstance(n_prefix, int) and 0 < n_prefix <= plan.u.size):
        raise ConfigError(f"the prefix must be 1..{plan.u.size} periods; got {n_prefix!r}")
    if isinstance(scale, ModalData):
        m = scale
        if m.nmodes != plan.modes:
            raise ConfigError(f"the arm's model has {m.nmodes} modes, the plan's {plan.modes}")
        label = "the arm given"
    else:
        if not (math.isfinite(scale) and scale > 0.0):
            raise ConfigError(f"the frequency scale must be positive; got {scale!r}")
        m = plan.modal.with_frequency_scale(float(scale))
        label = f"the arm at x {scale:g}"
    nmax = max(int(math.ceil(max_horizon / plan.dt)), 1)
    pb = _Problem(
        m, plan.dt, plan.target, plan.target, plan.u_limit, plan.rate_limit, [], 1e-4, nmax
    )
    x = plan.x[0].copy()
    for k in range(n_prefix):
        x = pb.Ad @ x + pb.P[0] * plan.u[k]
    pb.x0 = x
    rest = plan.u.size - n_prefix
    n = _shortest_feasible(lambda h: pb.solve(h) is not None, 0, nmax, max(rest, 1))
    if n is None:
        raise PlanError(f"no move to rest within {max_horizon:g} s for {label}")
    ub = pb.solve(n, smooth=True)
    if ub is None:
        ub = pb.solve(n)
    if ub is None:
        raise PlanError(f"the solver failed on the {n * plan.dt:g} s remainder it found feasible")
    u = np.concatenate([plan.u[:n_prefix], np.clip(ub, -plan.u_limit, plan.u_limit)])
    X = np.empty((u.size + 1, pb.ns))
    X[0] = plan.x[0]
    for k in range(u.size):
        X[k + 1] = pb.Ad @ X[k] + pb.P[0] * u[k]
    return dataclasses.replace(
        plan, u=u, x=X, modal=m, robust_scales=(), robust_truths=(), residual={}
    )
