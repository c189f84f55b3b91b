"""A move for an arm that is off the model: its frequency scale and tip mass fitted to the
move's first samples, and the rest of the move planned for the arm fitted.

A minimum-time plan is exact for the model it was made on and leaves the arm vibrating when the
frequencies are a few per cent off; a plan robust to a range is longer (docs/design.md). Here the
move starts as planned, the torques and the measured hub and tip of its first samples say which
arm it drives (:func:`fit_arm`), and the rest of the move is the minimum-time move to rest of
that arm from where the first part left it (:func:`branch_plan`).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np
from scipy.optimize import least_squares

from flexlink_control.core.errors import ConfigError
from flexlink_control.core.model.modal import ModalData
from flexlink_control.core.model.statespace import state_space
from flexlink_control.core.planning.lp import _Problem, _shortest_feasible, rigid_time
from flexlink_control.core.planning.plan import Plan, PlanError

__all__ = [
    "ArmEstimate",
    "COARSE_MASSES",
    "COARSE_SCALES",
    "MASS_GRID",
    "Refined",
    "SCALE_GRID",
    "arm_costs",
    "branch_plan",
    "fit_arm",
    "fitted_start",
    "refine_arm",
]

#: The frequency scales :func:`fit_arm` compares (0.8 .. 1.2 in steps of 0.02); the estimate is
#: refined between them.
SCALE_GRID = tuple(round(0.8 + 0.02 * i, 4) for i in range(21))


def _stacked(models, dt: float):
    """(Ad, Bd, C) of every model stacked: (m, ns, ns), (m, ns), (m, 2, ns)."""
    A, B, C = [], [], []
    for md in models:
        ss = state_space(md)
        Ad, Bd = ss.discretize(dt)
        A.append(Ad)
        B.append(Bd[:, 0])
        C.append(ss.C)
    if len({a.shape for a in A}) != 1:
        raise ConfigError("the candidate arms must have the same number of modes")
    return np.array(A), np.array(B), np.array(C)


def _interleaved(yc: np.ndarray, yt: np.ndarray) -> np.ndarray:
    """The measured hub and tip of samples 1..n, interleaved (the residuals' order)."""
    return np.stack([yc[1:], yt[1:]], axis=1).reshape(-1)


def _late(u: np.ndarray, d: int) -> np.ndarray:
    """The torques ``u`` acting ``d`` periods late (zero before)."""
    return np.concatenate([np.zeros(d), u[: u.size - d]]) if d else u


def _best_delay(costs_of, u: np.ndarray, delays) -> tuple[np.ndarray, int]:
    """(the costs, the delay) of the delay of ``delays`` whose least cost is least, the torques
    ``u`` shifted by it (``costs_of(u)``: every model's cost).
    """
    best = None
    for d in delays:
        costs = costs_of(_late(u, d))
        if best is None or costs.min() < best[1].min():
            best = (d, costs)
    return best[1], best[0]


def branch_plan(
    plan: Plan,
    scale: float | ModalData,
    n_prefix: int,
    *,
    x0=None,
    prefix=None,
    max_horizon: float = 20.0,
) -> Plan:
    """The plan's first ``n_prefix`` torques (or ``prefix``), then the minimum-time move to rest
    at the target of the plan's model with its frequencies scaled by ``scale`` (or of the model
    ``scale``), from the state the first torques leave that model in (from the plan's start, or
    ``x0``; at ``plan.u_limit`` and the plan's rate limit). The result's model and states are
    that model's: it ends at rest on the arm it was branched for.

    Parameters
    ----------
    plan : Plan
        The planned move (from rest at its start).
    scale : float or ModalData
        The frequency scale of the arm (> 0), or the arm's model (as many modes as the plan's).
    n_prefix : int
        Periods of the plan kept (0 < n_prefix <= the plan's length).
    x0 : ndarray, optional
        The arm's state at the start (:func:`fitted_start`; default the plan's, at rest).
    prefix : sequence of float, optional
        The torques of periods 0..n_prefix-1 (default the plan's): those that acted, then the
        plan's.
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
    head = np.asarray(plan.u[:n_prefix] if prefix is None else prefix[:n_prefix], dtype=float)
    if head.size != n_prefix:
        raise ConfigError(f"the prefix has {head.size} torques, {n_prefix} are needed")
    start = np.array(plan.x[0] if x0 is None else x0, dtype=float)
    x = start.copy()
    for k in range(n_prefix):
        x = pb.Ad @ x + pb.P[0] * head[k]
    pb.x0 = x
    rest = plan.u.size - n_prefix
    # the rigid body's time from there is a lower bound (its coordinate: x[0], its rate x[nq])
    t_rigid = rigid_time(m.J_command, x[0], x[pb.nq], plan.target, plan.u_limit)
    lo = max(int(math.floor(t_rigid / plan.dt)) - 1, 0)
    n = _shortest_feasible(lambda h: pb.solve(h) is not None, lo, nmax, max(rest, lo + 1))
    if n is None:
        raise PlanError(f"no move to rest within {max_horizon:g} s for {label}")
    ub = pb.solve(n, smooth=True)
    if ub is None:
        ub = pb.solve(n)
    if ub is None:
        raise PlanError(f"the solver failed on the {n * plan.dt:g} s remainder it found feasible")
    u = np.concatenate([head, np.clip(ub, -plan.u_limit, plan.u_limit)])
    X = np.empty((u.size + 1, pb.ns))
    X[0] = start
    for k in range(u.size):
        X[k + 1] = pb.Ad @ X[k] + pb.P[0] * u[k]
    return dataclasses.replace(
        plan, u=u, x=X, modal=m, robust_scales=(), robust_truths=(), residual={}
    )


#: The tip masses [kg] :func:`fit_arm` compares on a model from the link's physics (an unknown
#: payload: its inertia and mode shapes, not only its frequencies).
MASS_GRID = tuple(round(0.01 * i, 3) for i in range(11))

#: The coarser grid the re-planned move's fit starts from (11 scales by 6 tip masses: 66 arms
#: where the fine grids make 231; the fit is continued to the residual's minimum from its best
#: point, :func:`refine_arm`): the same arms found on 70 drawn arms, in a fifth less time.
COARSE_SCALES = tuple(round(0.8 + 0.04 * i, 4) for i in range(11))
COARSE_MASSES = tuple(round(0.02 * i, 3) for i in range(6))


@dataclass(frozen=True)
class ArmEstimate:
    """What :func:`fit_arm` found: the arm's frequency scale and tip mass (and the residuals
    over their grid), with their standard errors from the residual's curvature.
    """

    scale: float
    mass: float  # [kg] beyond the model's own (0 on a table model)
    delay: int  # periods the torques acted late, of those fitted
    cost: float  # the residual [rad^2] at the grid's best point
    costs: np.ndarray  # (masses, scales) residuals [rad^2]
    scales: tuple[float, ...]
    masses: tuple[float, ...]
    samples: int
    scale_std: float  # inf where the residual's curvature does not bound it
    mass_std: float
    #: the best scale or mass is at the grid's edge: the arm may be further off than it reaches
    at_edge: bool
    #: the modes' damping ratio where it was fitted too (:func:`refine_arm`), else None
    zeta: float | None = None
    zeta_std: float = math.inf


def arm_costs(models, dt: float, theta_c, theta_t, u, delays=(0,)) -> tuple[np.ndarray, int]:
    """(the least-squares residual [rad^2] of both measured channels for every model, the delay
    fitted): each model driven by the torques ``u``, its hub and tip outputs fitted to the
    measured ones over its whole initial state (rigid angle and rate, modal coordinates and
    rates) and a constant torque (variable projection). The hub's rigid response carries the
    arm's inertia, which a tip mass changes and a frequency scale does not: with it the two are
    told apart, where the deflection alone takes one for the other.

    Parameters
    ----------
    models : sequence of ModalData
        The candidate arms (the same number of modes).
    dt : float
        The period [s].
    theta_c, theta_t : ndarray, shape (n + 1,)
        The measured hub and tip angles at samples 0..n [rad].
    u : ndarray, shape (n,)
        The torque that acted over periods 0..n-1 [N m].
    delays : sequence of int
        Periods by which the torques may act late; the one with the least residual is kept.
    """
    yc, yt, u = (np.asarray(v, dtype=float) for v in (theta_c, theta_t, u))
    A, B, C = _stacked(models, dt)
    meas = _interleaved(yc, yt)
    return _best_delay(lambda ud: _both_costs(A, B, C, meas, ud), u, delays)


def _both_costs(A, B, C, meas, u) -> np.ndarray:
    r, Q = _projection(A, B, C, meas, u)
    proj = np.einsum("mki,mk->mi", Q, r)
    return np.maximum(np.einsum("mk,mk->m", r, r) - np.einsum("mi,mi->m", proj, proj), 0.0)


def _both_residuals(A, B, C, meas, u) -> np.ndarray:
    """Every model's residual vector (m, 2 n) after its least-squares initial state and
    constant torque (the vectors whose squared norms :func:`_both_costs` gives).
    """
    r, Q = _projection(A, B, C, meas, u)
    return r - np.einsum("mki,mi->mk", Q, np.einsum("mki,mk->mi", Q, r))


def _projection(A, B, C, meas, u, basis: bool = True):
    """(the residuals of the responses to ``u`` from rest (m, 2 n), an orthonormal basis of the
    responses to a unit initial state and a unit constant torque (m, 2 n, ns + 1); or, not
    ``basis``, those responses themselves).
    """
    m, ns = B.shape
    n = u.size
    x = np.zeros((m, ns, 1))
    Z = np.zeros((m, ns, ns + 1))  # the responses to a unit initial state and a unit torque
    Z[:, :, :ns] = np.eye(ns)
    Bc = B[:, :, None]
    Y = np.empty((m, n, 2))
    F = np.empty((m, n, 2, ns + 1))
    for k in range(n):
        x = A @ x + Bc * u[k]
        Z = A @ Z
        Z[:, :, ns] += B
        Y[:, k] = (C @ x)[:, :, 0]
        F[:, k] = C @ Z
    r = meas[None, :] - Y.reshape(m, 2 * n)
    if not basis:
        return r, F.reshape(m, 2 * n, ns + 1)
    Q, _ = np.linalg.qr(F.reshape(m, 2 * n, ns + 1))
    return r, Q


def fitted_start(model: ModalData, dt: float, theta_c, theta_t, u, delay: int = 0):
    """(the initial state, its standard errors, the constant torque [N m]) of the arm ``model``
    that fit the measured hub and tip best under the torques ``u`` (the least squares the
    residuals of :func:`arm_costs` are left by): where the samples say the arm started,
    deflected or moving.

    Parameters
    ----------
    model : ModalData
        The arm.
    dt : float
        The period [s].
    theta_c, theta_t : ndarray, shape (n + 1,)
        The measured hub and tip angles at samples 0..n [rad].
    u : ndarray, shape (n,)
        The torque that acted over periods 0..n-1 [N m].
    delay : int
        The periods the torques act late.
    """
    yc, yt, uu = (np.asarray(v, dtype=float) for v in (theta_c, theta_t, u))
    meas = _interleaved(yc, yt)
    A, B, C = _stacked([model], dt)
    r, F = _projection(A, B, C, meas, _late(uu, int(delay)), basis=False)
    F, r = F[0], r[0]
    coef = np.linalg.lstsq(F, r, rcond=None)[0]
    sigma2 = float(np.sum((r - F @ coef) ** 2)) / max(F.shape[0] - F.shape[1], 1)
    cov = np.linalg.pinv(F.T @ F) * sigma2
    return coef[:-1], np.sqrt(np.maximum(np.diag(cov)[:-1], 0.0)), float(coef[-1])


def _refine(costs: np.ndarray, i: int, step: float) -> tuple[float, float]:
    """(offset from the grid point i, the standard error's scale factor: 1 / sqrt(curvature))
    of the parabola through i and its neighbours; (0, inf) at an edge or without curvature.
    """
    if not 0 < i < costs.size - 1:
        return 0.0, math.inf
    a, b, c = costs[i - 1 : i + 2]
    den = a - 2.0 * b + c
    if not den > 0.0:
        return 0.0, math.inf
    curv = den / step**2  # d2 cost / dp2
    return float(0.5 * (a - c) / den) * step, 1.0 / math.sqrt(curv)


def fit_arm(
    models_at_mass,
    dt: float,
    theta_c,
    theta_t,
    u,
    scales=SCALE_GRID,
    masses=(0.0,),
    delays=(0,),
) -> ArmEstimate:
    """The arm of the grid of frequency scales x tip masses that fits both measured channels
    best (:func:`arm_costs`), refined by a parabola along each, with standard errors.

    Parameters
    ----------
    models_at_mass : callable
        ``models_at_mass(m)``: the model [ModalData] with ``m`` [kg] more at the tip (its
        frequencies at scale 1).
    dt : float
        The period [s].
    theta_c, theta_t : ndarray, shape (n + 1,)
        The measured hub and tip angles at samples 0..n [rad].
    u : ndarray, shape (n,)
        The torque that acted over periods 0..n-1 [N m].
    scales, masses : sequence of float
        The grid (each increasing and evenly spaced; masses may be the one 0).
    delays : sequence of int
        Periods by which the torques may act late.
    """
    yc, yt, uu = (np.asarray(v, dtype=float) for v in (theta_c, theta_t, u))
    n = uu.size
    if yc.shape != (n + 1,) or yt.shape != (n + 1,):
        raise ConfigError(f"{n} torques need {n + 1} measurements; got {yc.size}, {yt.size}")
    if n < 10 or not (np.all(np.isfinite(yc)) and np.all(np.isfinite(yt))):
        raise ConfigError(f"a fit needs at least 10 finite samples; got {n}")
    g, ms = np.asarray(scales, dtype=float), np.asarray(masses, dtype=float)
    for name, v, least in (("scale", g, 3), ("mass", ms, 1)):
        d = np.diff(v)
        if v.size < least or np.any(d <= 0.0) or (d.size and not np.allclose(d, d[0])):
            raise ConfigError(
                f"the {name} grid must be evenly spaced and increasing; got {list(v)}"
            )
    base = [models_at_mass(float(m)) for m in ms]
    models = [b.with_frequency_scale(float(s)) for b in base for s in g]
    costs, delay = arm_costs(models, dt, yc, yt, uu, delays)
    costs = costs.reshape(ms.size, g.size)
    im, js = (int(v) for v in np.unravel_index(int(np.argmin(costs)), costs.shape))
    ds, fs = _refine(costs[im], int(js), float(g[1] - g[0]))
    dm, fm = (
        (0.0, math.inf) if ms.size < 3 else _refine(costs[:, js], int(im), float(ms[1] - ms[0]))
    )
    best = float(costs[im, js])
    sigma2 = best / max(2 * n - (base[0].nmodes * 2 + 3), 1)  # the residual's variance
    return ArmEstimate(
        scale=float(g[js]) + ds,
        mass=max(float(ms[im]) + dm, 0.0),
        delay=delay,
        cost=best,
        costs=costs,
        scales=tuple(float(v) for v in g),
        masses=tuple(float(v) for v in ms),
        samples=n,
        scale_std=math.sqrt(2.0 * sigma2) * fs,
        mass_std=math.sqrt(2.0 * sigma2) * fm,
        at_edge=bool(js in (0, g.size - 1) or (ms.size > 1 and im == ms.size - 1)),
    )


@dataclass(frozen=True)
class Refined:
    """What :func:`refine_arm` found: the parameters, their standard errors, the residual."""

    params: np.ndarray
    std: np.ndarray  # inf where the Jacobian does not bound a parameter
    cost: float  # [rad^2]
    evaluations: int  # of the residual (each Jacobian one batched pass)
    converged: bool


def refine_arm(
    model_of, dt: float, theta_c, theta_t, u, start, lower, upper, typical, *, delay: int = 0
) -> Refined:
    """The parameters ``p`` of the arm ``model_of(p)`` whose response fits both measured channels
    best (the residual of :func:`arm_costs`, over the arm's initial state and a constant torque),
    from ``start`` within the bounds: scipy's trust-region reflective least squares, each
    Jacobian's finite-difference columns in one batched pass, the standard errors from the
    Jacobian at the minimum. A grid is exact only at its points, and a parabola along each axis
    misses a valley the parameters share (a tip mass and a frequency scale); this is the fit
    continued to the minimum.

    Parameters
    ----------
    model_of : callable
        ``model_of(p)``: the arm [ModalData] of the parameters ``p`` (every one with the same
        number of modes).
    dt : float
        The period [s].
    theta_c, theta_t : ndarray, shape (n + 1,)
        The measured hub and tip angles at samples 0..n [rad].
    u : ndarray, shape (n,)
        The torque that acted over periods 0..n-1 [N m].
    start, lower, upper, typical : sequence of float
        The first guess, the bounds and each parameter's typical size (its finite-difference
        step is a hundredth of it).
    delay : int
        The periods the torques act late.
    """
    yc, yt, uu = (np.asarray(v, dtype=float) for v in (theta_c, theta_t, u))
    lo, hi, size = (np.asarray(v, dtype=float) for v in (lower, upper, typical))
    meas = _interleaved(yc, yt)
    ud = _late(uu, int(delay))

    def residuals(ps) -> np.ndarray:
        return _both_residuals(*_stacked([model_of(p) for p in ps], dt), meas, ud)

    def jac(p) -> np.ndarray:
        h = 0.01 * size
        h = np.where(p + h > hi, -h, h)  # a step that stays within the bounds
        r = residuals([p] + [p + hi_ for hi_ in np.diag(h)])
        return ((r[1:] - r[0]) / h[:, None]).T

    x0 = np.clip(np.asarray(start, dtype=float), lo, hi)
    res = least_squares(
        lambda p: residuals([p])[0], x0, jac=jac, bounds=(lo, hi), x_scale=size, max_nfev=40
    )
    J = res.jac
    dof = max(J.shape[0] - J.shape[1] - _stacked([model_of(res.x)], dt)[0].shape[1] - 1, 1)
    sigma2 = 2.0 * res.cost / dof
    JtJ = J.T @ J
    if np.linalg.cond(JtJ) < 1e14:  # (else a direction the data do not bound: inf)
        std = np.sqrt(np.maximum(np.diag(np.linalg.inv(JtJ)), 0.0) * sigma2)
    else:
        std = np.full(J.shape[1], np.inf)
    return Refined(res.x.copy(), std, float(2.0 * res.cost), int(res.nfev), bool(res.status > 0))
