"""The minimum-time linear program: the horizon's bisection, the least-variation solve, the
robust ends, the residual vibration of a plan.
"""

from __future__ import annotations

import math
import time
from collections.abc import Mapping

import numpy as np
from scipy.optimize import linprog

from flexlink_control.core.errors import ConfigError
from flexlink_control.core.model import ModalData, state_space
from flexlink_control.core.planning.plan import Plan, PlanError


# ---------------------------------------------------------------------- solver
def _rest(ns: int, angle: float) -> np.ndarray:
    x = np.zeros(ns)
    x[0] = angle
    return x


def _responses(Ad: np.ndarray, Bd: np.ndarray, n: int) -> np.ndarray:
    """P with P[j] = Ad^j Bd for j < n: column k of the input-to-x_N map is P[n - 1 - k]."""
    P = np.empty((n, Ad.shape[0]))
    b = Bd[:, 0].copy()
    for j in range(n):
        P[j] = b
        b = Ad @ b
    return P


class _Problem:
    """The LP pieces for one set of models, reusable across horizons."""

    def __init__(self, modal, dt, start, target, u_limit, rate_limit, truths, vib_tol, nmax):
        self.dt, self.u_limit, self.rate_limit = dt, u_limit, rate_limit
        ss = state_space(modal)
        self.ns = ns = ss.A.shape[0]
        self.nq = nq = ns // 2
        self.Ad, Bd = ss.discretize(dt)
        self.P = _responses(self.Ad, Bd, nmax)
        self.x0, self.xf = _rest(ns, start), _rest(ns, target)
        # the robust truths: the modal coordinates only (the rigid end is the nominal one; a
        # payload's other inertia ends elsewhere, which only feedback can correct)
        self.robust = []
        for ms in truths:
            sr = state_space(ms)
            if sr.A.shape != ss.A.shape:
                raise ConfigError(
                    f"a robust truth has {ms.nmodes} modes, the planned model {modal.nmodes}"
                )
            Ar, Br = sr.discretize(dt)
            c = np.abs(sr.tip_row[1:nq])  # tip per unit modal coordinate
            k = nq - 1
            # |c_j q_j| and |c_j q_j' / omega_j| each within tol / (2 k): the tip's residual
            # vibration amplitude within tol
            w = np.concatenate([c, c / ms.omega]) * (2 * k) / vib_tol
            rows = np.r_[1:nq, nq + 1 : ns]
            self.robust.append((Ar, _responses(Ar, Br, nmax), rows, w))

    def constraints(self, n: int):
        """(A_eq, b_eq, A_ub, b_ub) for horizon n, rows scaled to unit size."""
        M = self.P[n - 1 :: -1].T if n > 0 else np.zeros((self.ns, 0))  # ns x n
        b = self.xf - np.linalg.matrix_power(self.Ad, n) @ self.x0
        s = np.maximum(np.abs(M).max(axis=1), 1e-300)
        A_eq, b_eq = M / s[:, None], b / s
        ub_rows, ub_rhs = [], []
        for Ar, Pr, rows, w in self.robust:
            Mr = Pr[n - 1 :: -1].T[rows] * w[:, None]
            br = ((self.xf - np.linalg.matrix_power(Ar, n) @ self.x0)[rows]) * w
            # |Mr u - br| <= 1
            ub_rows += [Mr, -Mr]
            ub_rhs += [1.0 + br, 1.0 - br]
        if math.isfinite(self.rate_limit):
            D = np.diff(np.eye(n), axis=0)  # u_{k+1} - u_k
            # from rest (u_-1 = 0) and to rest (u_n = 0) as well
            E = np.vstack([np.eye(1, n), D, -np.eye(1, n, n - 1)])
            ub_rows += [E, -E]
            r = np.full(E.shape[0], self.rate_limit)
            ub_rhs += [r, r]
        if ub_rows:
            return A_eq, b_eq, np.vstack(ub_rows), np.concatenate(ub_rhs)
        return A_eq, b_eq, None, None

    def solve(self, n: int, smooth: bool = False):
        """The torques of a feasible n-period move (None if infeasible); ``smooth``: the one with
        the least total variation.
        """
        A_eq, b_eq, A_ub, b_ub = self.constraints(n)
        lim = self.u_limit
        if not smooth:
            res = linprog(
                np.zeros(n),
                A_ub=A_ub,
                b_ub=b_ub,
                A_eq=A_eq,
                b_eq=b_eq,
                bounds=[(-lim, lim)] * n,
                method="highs-ipm",
            )
            return res.x if res.status == 0 else None
        # variables [u (n), t (n + 1)] with t_k >= |u_k - u_{k-1}| (u_-1 = u_n = 0)
        E = np.vstack([np.eye(1, n), np.diff(np.eye(n), axis=0), -np.eye(1, n, n - 1)])
        m = E.shape[0]
        eye = np.eye(m)
        rows = [np.hstack([E, -eye]), np.hstack([-E, -eye])]
        rhs = [np.zeros(m), np.zeros(m)]
        if A_ub is not None:
            rows.append(np.hstack([A_ub, np.zeros((A_ub.shape[0], m))]))
            rhs.append(b_ub)
        res = linprog(
            np.concatenate([np.zeros(n), np.ones(m)]),
            A_ub=np.vstack(rows),
            b_ub=np.concatenate(rhs),
            A_eq=np.hstack([A_eq, np.zeros((A_eq.shape[0], m))]),
            b_eq=b_eq,
            bounds=[(-lim, lim)] * n + [(0, None)] * m,
            method="highs-ipm",
        )
        return res.x[:n] if res.status == 0 else None


def _check_plan_args(dt, u_max, margin, rate_limit, robust_scales, vibration_tol, robust) -> None:
    if not dt > 0.0:
        raise ConfigError(f"the period must be positive; got {dt!r}")
    if not u_max > 0.0 or not math.isfinite(u_max):
        raise ConfigError(f"u_max must be positive and finite to plan a move; got {u_max!r}")
    if not 0.0 <= margin < 1.0:
        raise ConfigError(f"the torque margin must be in [0, 1); got {margin!r}")
    if not rate_limit > 0.0:
        raise ConfigError(f"the rate limit must be positive; got {rate_limit!r}")
    if robust and not vibration_tol > 0.0:
        raise ConfigError(f"the vibration tolerance must be positive; got {vibration_tol!r}")
    if any(not s > 0.0 for s in robust_scales):
        raise ConfigError(f"frequency scales must be positive; got {robust_scales!r}")


def rigid_time(J: float, angle: float, rate: float, target: float, u_limit: float) -> float:
    """The rigid body's minimum time [s] from ``angle`` at ``rate`` to rest at ``target`` with
    |u| <= ``u_limit`` (bang-bang, one switch: a lower bound on any move of the arm, whose
    rigid coordinate obeys J q0'' = u).

    Parameters
    ----------
    J : float
        The inertia the torque drives [kg m^2].
    angle, rate : float
        The rigid coordinate and its rate [rad, rad/s].
    target : float
        The angle to rest at [rad].
    u_limit : float
        The torque bound [N m].
    """
    a = u_limit / J
    d = target - angle
    lean = d - rate * abs(rate) / (2.0 * a)  # where a full brake from now would stop, to go
    if lean == 0.0:
        return abs(rate) / a
    s = math.copysign(1.0, lean)
    return (-s * rate + 2.0 * math.sqrt(0.5 * rate * rate + s * a * d)) / a


def _shortest_feasible(feasible, lo: int, nmax: int, guess: int) -> int | None:
    """The fewest periods n in (lo, nmax] with ``feasible(n)`` (monotone in n), from ``lo``
    known infeasible and a first ``guess``: up from an infeasible guess by a step of an eighth
    of it, doubled each time, until feasible (a guess is usually a few per cent short), then
    bisection. None if even ``nmax`` is infeasible.
    """
    hi = min(max(guess, lo + 1), nmax)
    step = max(hi // 8, 1)
    while not feasible(hi):
        if hi == nmax:
            return None
        lo, hi, step = hi, min(hi + step, nmax), 2 * step
    while hi - lo > 1:
        mid = (lo + hi) // 2
        if feasible(mid):
            hi = mid
        else:
            lo = mid
    return hi


def plan_for(
    cfg,
    start: float,
    target: float,
    *,
    margin: float | None = None,
    modes: int | None = None,
    **kw,
) -> "Plan":
    """The move of a controller config's arm (:class:`~flexlink_control.core.parameters.config.
    ControllerConfig`): its model with max(design, truth) modes at its period, within its
    ``control.u_max`` (1 - margin) and its ``control.rate_limit``, so that the feedforward is a
    torque the law can apply. ``margin`` None: ``reference.plan_margin``.

    Parameters
    ----------
    cfg : ControllerConfig
        The controller config.
    start, target : float
        The move [rad].
    margin : float, optional
        The torque margin (default: the config's ``reference.plan_margin``).
    modes : int, optional
        Modes of the model planned on (default: max(design, truth) modes).
    **kw
        More of :func:`plan_move`'s keywords (``robust_scales``, ``progress`` ...); a
        ``rate_limit`` given here wins over the config's.
    """
    kw.setdefault("rate_limit", cfg.control.rate_limit)
    m = cfg.reference.plan_margin if margin is None else margin
    md = cfg.model.modal(modes or max(cfg.design_modes, cfg.verify.truth_modes))
    return plan_move(md, cfg.dt, start, target, cfg.control.u_max, margin=m, **kw)


def plan_move(
    modal: ModalData,
    dt: float,
    start: float,
    target: float,
    u_max: float,
    *,
    margin: float = 0.0,
    rate_limit: float = math.inf,
    robust_scales: tuple[float, ...] = (),
    robust_truths: Mapping[str, ModalData] | None = None,
    vibration_tol: float = 1e-4,
    max_horizon: float = 20.0,
    smooth: bool = True,
    progress=None,
) -> Plan:
    """The minimum-time rest-to-rest move from ``start`` to ``target`` [rad] of ``modal``'s
    model at period ``dt``, with |u| <= u_max (1 - margin) and, if finite, |u_k+1 - u_k| <=
    ``rate_limit`` [N m per period]; with ``robust_scales`` the tip's residual vibration is
    within ``vibration_tol`` [rad] on the models with the frequencies scaled so. ``progress``
    (horizon [s], feasible) is called after every LP.

    Parameters
    ----------
    modal : ModalData
        The model the plan is made on.
    dt : float
        The period [s].
    start, target : float
        The move's angles [rad].
    u_max : float
        The torque limit [N m].
    margin : float
        The fraction of u_max kept for the feedback (0 <= margin < 1).
    rate_limit : float
        The largest torque change per period [N m]; inf for none.
    robust_scales : tuple of float
        Frequency scales of the truths the move must also end at rest on (within vibration_tol).
    robust_truths : mapping of str to ModalData, optional
        More truths the move must end at rest on (their modes; as many modes as ``modal``), by
        label: a payload range (``flexlink plan --robust-payload``).
    vibration_tol : float
        The residual tip vibration allowed on those truths [rad].
    max_horizon : float
        The longest move searched [s].
    smooth : bool
        At the minimum time, the least total variation of the torque.
    progress : callable, optional
        Called with (horizon [s], feasible) after every LP.
    """
    extra = dict(robust_truths or {})
    robust = bool(robust_scales) or bool(extra)
    _check_plan_args(dt, u_max, margin, rate_limit, robust_scales, vibration_tol, robust)
    t0 = time.perf_counter()
    lim = u_max * (1.0 - margin)
    move = abs(target - start)
    rigid = 2.0 * math.sqrt(move * modal.J_command / lim)
    nmax = max(int(math.ceil(max_horizon / dt)), 1)
    truths = [modal.with_frequency_scale(s) for s in robust_scales] + list(extra.values())
    pb = _Problem(modal, dt, start, target, lim, rate_limit, truths, vibration_tol, nmax)
    solves = 0

    def feasible(n: int) -> bool:
        nonlocal solves
        solves += 1
        ok = pb.solve(n) is not None
        if progress is not None:
            progress(n * dt, ok)
        return ok

    if move == 0.0:
        n = 1
    else:
        lo = max(int(math.floor(rigid / dt)) - 1, 0)  # infeasible (rigid bound)
        n = _shortest_feasible(feasible, lo, nmax, int(math.ceil(1.25 * rigid / dt)))
        if n is None:
            raise PlanError(
                f"no move from {start:g} to {target:g} rad within {max_horizon:g} s at "
                f"|u| <= {lim:g} N m"
            )
    u = pb.solve(n, smooth=smooth) if smooth else pb.solve(n)
    solves += 1
    if u is None:  # the smoothing LP failed where the feasibility one did not: take that one
        u = pb.solve(n)
        solves += 1
    if u is None:
        raise PlanError(f"the solver failed on the {n * dt:g} s move it had found feasible")
    u = np.clip(u, -lim, lim)
    x = np.empty((n + 1, pb.ns))
    x[0] = pb.x0
    Bd = pb.P[0]
    for k in range(n):
        x[k + 1] = pb.Ad @ x[k] + Bd * u[k]
    plan = Plan(
        dt=dt,
        start=float(start),
        target=float(target),
        u=u,
        x=x,
        modal=modal,
        u_limit=lim,
        u_max=float(u_max),
        margin=float(margin),
        rate_limit=float(rate_limit),
        robust_scales=tuple(float(s) for s in robust_scales),
        robust_truths=tuple(extra),
        vibration_tol=float(vibration_tol) if robust else 0.0,
        rigid_bound=rigid,
        lp_solves=solves,
    )
    plan.residual = residual_vibration(plan, truths=extra)
    plan.solve_seconds = time.perf_counter() - t0
    return plan


def residual_vibration(plan: Plan, scales=None, truths: Mapping | None = None) -> dict:
    """After the planned torques end: the nominal end state's error and the tip's residual
    vibration amplitude [rad] on the nominal model, on each frequency-scaled truth
    (``tip_vibration_x<scale>``) and on each labelled truth (``tip_vibration_<label>``).

    Parameters
    ----------
    plan : Plan
        The plan.
    scales : sequence of float, optional
        Frequency scales (default: the plan's robust ones).
    truths : mapping of str to ModalData, optional
        Labelled truths (a payload range).
    """
    out = {}
    ss = state_space(plan.modal)
    nq = ss.A.shape[0] // 2
    xf = _rest(ss.A.shape[0], plan.target)
    out["end_state_error"] = float(np.abs(plan.x[-1] - xf).max())
    models = {
        f"x{s:g}": plan.modal.with_frequency_scale(s)
        for s in (1.0, *(plan.robust_scales if scales is None else scales))
    }
    models.update(truths or {})
    for name, ms in models.items():
        sr = state_space(ms)
        Ad, Bd = sr.discretize(plan.dt)
        x = plan.x[0].copy()
        for uk in plan.u:
            x = Ad @ x + Bd[:, 0] * uk
        c = sr.tip_row[1:nq]
        amp = np.hypot(x[1:nq], x[nq + 1 :] / ms.omega)
        out[f"tip_vibration_{name}"] = float(np.abs(c) @ amp)
    return out
