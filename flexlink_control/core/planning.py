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

from __future__ import annotations

import dataclasses
import json
import math
import time
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from scipy.optimize import linprog

from flexlink_control.core.actuator import Actuator
from flexlink_control.core.errors import ConfigError, FlexlinkError
from flexlink_control.core.model import ModalData, state_space

__all__ = [
    "Plan",
    "PlanError",
    "PlannedReference",
    "MoveSequence",
    "plan_move",
    "plan_for",
    "payload_truths",
    "load_plan",
    "PLAN_FORMAT",
]

PLAN_FORMAT = "flexlink-plan/1"


class PlanError(FlexlinkError):
    """No plan: infeasible within the horizon searched, or the solver failed."""


@dataclass
class Plan:
    """A planned rest-to-rest move: torque per period and the model's state at every sample."""

    dt: float
    start: float
    target: float
    u: np.ndarray  # (N,) torque over period k [N m]
    x: np.ndarray  # (N + 1, 2 (modes + 1)) model state at sample k
    modal: ModalData  # the model it was planned on
    u_limit: float  # the bound the plan keeps [N m] (u_max (1 - margin))
    u_max: float
    margin: float
    rate_limit: float  # [N m per period], inf for none
    robust_scales: tuple[float, ...] = ()
    #: labels of the other truths the move ends at rest on (``flexlink plan --robust-payload``)
    robust_truths: tuple[str, ...] = ()
    vibration_tol: float = 0.0  # [rad] of tip vibration on the robust truths
    rigid_bound: float = 0.0  # the rigid bang-bang time at u_limit [s]
    solve_seconds: float = 0.0
    lp_solves: int = 0
    residual: dict = field(default_factory=dict)

    @property
    def horizon(self) -> float:
        """The move's duration [s]."""
        return self.u.size * self.dt

    @property
    def modes(self) -> int:
        """Modes of the model the plan was made for."""
        return self.modal.nmodes

    def tip(self) -> np.ndarray:
        """The planned tip angle at every sample [rad]."""
        return self.x @ state_space(self.modal).tip_row

    def hub(self) -> np.ndarray:
        """The planned clamped (hub) angle at every sample [rad]."""
        return self.x @ state_space(self.modal).C[0]

    def hub_rate(self) -> np.ndarray:
        """The planned clamped (hub) angle's rate at every sample [rad/s]."""
        C0 = state_space(self.modal).C[0]
        nq = C0.size // 2
        return self.x[:, nq:] @ C0[:nq]

    # ------------------------------------------------------------------ file
    def to_dict(self) -> dict:
        """The plan as JSON-ready data (what ``flexlink plan`` writes)."""
        m = self.modal
        return {
            "format": PLAN_FORMAT,
            "dt": self.dt,
            "start": self.start,
            "target": self.target,
            "horizon_s": self.horizon,
            "rigid_bound_s": self.rigid_bound,
            "u_max": self.u_max,
            "margin": self.margin,
            "u_limit": self.u_limit,
            "rate_limit": None if math.isinf(self.rate_limit) else self.rate_limit,
            "robust_scales": list(self.robust_scales),
            "robust_truths": list(self.robust_truths),
            "vibration_tol": self.vibration_tol,
            "solve_seconds": self.solve_seconds,
            "lp_solves": self.lp_solves,
            "residual": self.residual,
            "model": {
                "omega": m.omega.tolist(),
                "phi_prime_0": m.phi_prime_0.tolist(),
                "phi_tip": m.phi_tip.tolist(),
                "J": float(m.J),
                "length": float(m.length),
                "zeta": np.broadcast_to(m.zeta, m.omega.shape).tolist(),
                "actuator": dataclasses.asdict(m.actuator),
                "tip_sensor": m.tip_sensor,
            },
            "u": self.u.tolist(),
            "x": self.x.tolist(),
        }

    def save(self, path: str | Path) -> None:
        """Write the plan as JSON to ``path``.

        Parameters
        ----------
        path : str or Path
            The file written.
        """
        Path(path).write_text(json.dumps(self.to_dict()) + "\n")

    @classmethod
    def from_dict(cls, d: dict, where: str = "plan") -> "Plan":
        """A plan read back from :meth:`to_dict`'s data (``where`` names it in errors).

        Parameters
        ----------
        d : dict
            The data of :meth:`to_dict`.
        where : str
            What the data is, in errors (a file's name).
        """
        if not isinstance(d, dict) or d.get("format") != PLAN_FORMAT:
            raise ConfigError(f"{where}: not a plan file (format {PLAN_FORMAT} expected)")
        try:
            m = d["model"]
            modal = ModalData(
                omega=np.asarray(m["omega"], float),
                phi_prime_0=np.asarray(m["phi_prime_0"], float),
                phi_tip=np.asarray(m["phi_tip"], float),
                J=float(m["J"]),
                length=float(m["length"]),
                zeta=np.asarray(m["zeta"], float),
                actuator=Actuator(**m.get("actuator", {})),
                tip_sensor=str(m.get("tip_sensor", "angle")),
            )
            u = np.asarray(d["u"], float)
            x = np.asarray(d["x"], float)
            rl = d.get("rate_limit")
            plan = cls(
                dt=float(d["dt"]),
                start=float(d["start"]),
                target=float(d["target"]),
                u=u,
                x=x,
                modal=modal,
                u_limit=float(d["u_limit"]),
                u_max=float(d["u_max"]),
                margin=float(d["margin"]),
                rate_limit=math.inf if rl is None else float(rl),
                robust_scales=tuple(float(s) for s in d.get("robust_scales", ())),
                robust_truths=tuple(str(s) for s in d.get("robust_truths", ())),
                vibration_tol=float(d.get("vibration_tol", 0.0)),
                rigid_bound=float(d.get("rigid_bound_s", 0.0)),
                solve_seconds=float(d.get("solve_seconds", 0.0)),
                lp_solves=int(d.get("lp_solves", 0)),
                residual=dict(d.get("residual", {})),
            )
        except (KeyError, TypeError, ValueError) as exc:
            raise ConfigError(
                f"{where}: a plan file with a missing or bad field ({exc})"
            ) from None
        ns = 2 * (modal.nmodes + 1)
        if u.ndim != 1 or x.shape != (u.size + 1, ns) or not (np.isfinite(u).all()):
            raise ConfigError(f"{where}: torque and state arrays do not fit the model")
        return plan


def load_plan(path: str | Path) -> Plan:
    """A plan file written by :meth:`Plan.save` (``flexlink plan``).

    Parameters
    ----------
    path : str or Path
        A file of ``flexlink plan``.
    """
    p = Path(path)
    try:
        d = json.loads(p.read_text())
    except OSError as exc:
        raise ConfigError(f"cannot read the plan file {p}: {exc.strerror}") from None
    except json.JSONDecodeError as exc:
        raise ConfigError(f"{p}: not JSON ({exc.msg}, line {exc.lineno})") from None
    return Plan.from_dict(d, str(p))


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


def _shortest_feasible(feasible, lo: int, nmax: int, guess: int) -> int | None:
    """The fewest periods n in (lo, nmax] with ``feasible(n)`` (monotone in n), from ``lo``
    known infeasible and a first ``guess``: doubling until feasible, then bisection. None if
    even ``nmax`` is infeasible.
    """
    hi = min(max(guess, lo + 1), nmax)
    while not feasible(hi):
        if hi == nmax:
            return None
        lo, hi = hi, min(2 * hi, nmax)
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
    """The move of a controller config's arm (:class:`~flexlink_control.core.config.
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


def payload_truths(params: Mapping, masses, modes: int) -> dict[str, ModalData]:
    """The truths of a payload range by label (``m_p=0.05kg``): the arm of fo_smc's flat
    ``params`` with each tip mass ``model.m_p`` [kg], ``modes`` modes, for
    :func:`plan_move`'s ``robust_truths``.

    Parameters
    ----------
    params : mapping
        fo_smc's parameters (flat; ``model.source`` must be ``physics``).
    masses : sequence of float
        The tip masses [kg], each >= 0.
    modes : int
        Modes of each truth.

    Raises
    ------
    ConfigError
        For a table model (it has no mode shapes for another payload) or a bad mass.
    """
    from flexlink_control.core.config import ControllerConfig

    if any(not (math.isfinite(m) and m >= 0.0) for m in masses):
        raise ConfigError(f"payload masses must be >= 0 kg; got {list(masses)!r}")
    if params.get("model.source", "table") != "physics":
        raise ConfigError(
            "a payload range needs model.source physics (the modes of the arm with a tip mass); "
            "a table model has no mode shapes for another payload"
        )
    return {
        f"m_p={m:g}kg": ControllerConfig.coerce(dict(params, **{"model.m_p": m})).model.modal(
            modes
        )
        for m in masses
    }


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


# ---------------------------------------------------------------------- the reference
class PlannedReference:
    """A plan as the FO-SMC reference: the planned state (its design-model part) is x_d and
    the planned torque the feedforward, so the sliding mode acts on the deviation from the plan.

    The law needs x_d only through Gamma x_d and Gamma x_d' (:meth:`FOSMC.law`), and x_d' =
    A x_d + B u_ff of the design model is exact between samples (the plan holds each torque
    over its period). The modes the plan knows beyond the design model deflect the measurement
    along the plan; that deflection is taken off the measurement before the observer sees it
    (as ``reference.feedforward: quasi_static`` does for its static one).

    :meth:`full` gives, per time, ``(theta_d, Gamma x_d, Gamma x_d', dy_c, dy_t)``: the planned
    tip angle, the two products, and the offsets off the hub and tip measurement; a controller
    built for a planned reference (``FOSMC(planned=True)``) reads them so. Time runs from the
    first measurement; after the move the reference rests on the target.

    Parameters
    ----------
    plan : Plan
        The plan (with at least the design model's modes).
    design : Design
        The design the plan is bound to (same model, same period).
    """

    mode = "planned"

    def __init__(self, plan: Plan, design) -> None:
        dm = design.design_model
        n = dm.nmodes
        if plan.modes < n:
            raise ConfigError(
                f"the plan knows {plan.modes} modes, the design model {n}: re-plan with "
                "'flexlink plan' for this controller"
            )
        if abs(plan.dt - design.dt) > 1e-12:
            raise ConfigError(
                f"the plan is at {1 / plan.dt:g} Hz, the controller at {1 / design.dt:g} Hz: "
                "re-plan with 'flexlink plan' for this controller"
            )
        mine = state_space(plan.modal, n)
        if not (
            np.allclose(mine.A, dm.A, rtol=1e-9, atol=1e-12)
            and np.allclose(mine.B, dm.B, rtol=1e-9, atol=1e-12)
            and np.allclose(mine.C, dm.C, rtol=1e-9, atol=1e-12)
        ):
            raise ConfigError(
                "the plan was made for another model than this controller's design model: "
                "re-plan with 'flexlink plan' for this controller"
            )
        self.plan = plan
        self.dt = plan.dt
        nq_p, nq = plan.modes + 1, n + 1
        idx = np.r_[0:nq, nq_p : nq_p + nq]
        X = plan.x
        Xd = X[:, idx]
        U = np.append(plan.u, 0.0)  # at rest on the target after the move
        gam = design.surface.Gamma[0]
        sp = state_space(plan.modal)  # the plan's model: hub and tip of all its modes
        C, tip = sp.C, sp.tip_row  # C: what is measured (the tip channel may be a strain)
        self._theta = X @ tip
        self._gxd = Xd @ gam
        self._gdxd = (Xd @ dm.A.T + np.outer(U, dm.B[:, 0])) @ gam
        off = X @ C.T - Xd @ dm.C.T
        self._off_c, self._off_t = off[:, 0], off[:, 1]
        self._dtheta = X[:, nq_p:] @ tip[:nq_p]  # the tip's rate (the row acts on positions)
        self._last = X.shape[0] - 1

    @property
    def target(self) -> float:
        """The move's target angle [rad]."""
        return self.plan.target

    def _k(self, t: float) -> int:
        k = int(round(t / self.dt))
        return 0 if k < 0 else (self._last if k > self._last else k)

    def full(self, t: float) -> tuple[float, float, float, float, float]:
        """The law's reference tuple at t: (theta_d, Gamma x_d, Gamma x_d', dy_c, dy_t).

        Parameters
        ----------
        t : float
            Time from the start of the move [s].
        """
        k = self._k(t)
        return (
            float(self._theta[k]),
            float(self._gxd[k]),
            float(self._gdxd[k]),
            float(self._off_c[k]),
            float(self._off_t[k]),
        )

    def __call__(self, t: float) -> tuple[float, float, float]:
        """The planned tip angle and rate at t (and 0: the plan's acceleration is not kept)."""
        k = self._k(t)
        return float(self._theta[k]), float(self._dtheta[k]), 0.0

    def envelope(self, horizon: float = 20.0, dt: float = 0.001) -> tuple[float, float, float]:
        """(lowest, highest, fastest |rate|) of the planned tip (the monitor's runaway limits).

        Parameters
        ----------
        horizon : float
            Not used (the plan's own length is scanned).
        dt : float
            Not used.
        """
        th = self._theta
        return float(th.min()), float(th.max()), float(np.abs(self._dtheta).max())


class MoveSequence:
    """Planned moves one after another, each started at a time, as one reference (what fo_smc
    runs with ``reference.mode: planned`` and no plan file: it holds the first measured angle and
    plans a move per goal).

    Before the first move and between moves the reference rests: x_d is the rest state at the
    last target (Gamma x_d = Gamma_theta theta, Gamma x_d' = 0, no offsets). A move must start
    where the one before it ends, at rest, and no earlier than its end. :meth:`full` gives the
    tuple of :class:`PlannedReference`.

    Parameters
    ----------
    design : Design
        The design every move is bound to.
    hold : float
        The angle held before the first move [rad].
    """

    mode = "planned"

    def __init__(self, design, hold: float) -> None:
        if not math.isfinite(hold):
            raise ConfigError(f"the hold angle must be finite; got {hold!r}")
        self._design = design
        self._g_pos = float(design.surface.Gamma[0][0])
        self.hold = float(hold)
        self.moves: list[tuple[float, PlannedReference]] = []

    @property
    def target(self) -> float:
        """Where the reference rests after the last move."""
        return self.moves[-1][1].target if self.moves else self.hold

    @property
    def end_time(self) -> float:
        """When the last move ends [s] (-inf before the first)."""
        if not self.moves:
            return -math.inf
        t0, r = self.moves[-1]
        return t0 + r.plan.horizon

    def add(self, t_start: float, plan: Plan) -> PlannedReference:
        """Start ``plan`` at ``t_start`` [s] (bound to the design); returns the bound move.

        Parameters
        ----------
        t_start : float
            When the move starts [s].
        plan : Plan
            The move, starting where the sequence rests.
        """
        if abs(plan.start - self.target) > 1e-9:
            raise ConfigError(
                f"the move starts at {plan.start:.6g} rad but the reference rests at "
                f"{self.target:.6g} rad"
            )
        if t_start < self.end_time - 1e-12:
            raise ConfigError(
                f"a move cannot start at {t_start:g} s, before the last one ends "
                f"({self.end_time:g} s)"
            )
        r = PlannedReference(plan, self._design)
        self.moves.append((float(t_start), r))
        return r

    def _current(self, t: float):
        for t0, r in reversed(self.moves):
            if t >= t0 - 1e-12:
                return t0, r
        return None

    def full(self, t: float) -> tuple[float, float, float, float, float]:
        """The law's reference tuple at t from the move under way (at rest: the hold angle).

        Parameters
        ----------
        t : float
            Time from the first measurement [s].
        """
        cur = self._current(t)
        if cur is None:
            return self.hold, self._g_pos * self.hold, 0.0, 0.0, 0.0
        t0, r = cur
        return r.full(t - t0)

    def __call__(self, t: float) -> tuple[float, float, float]:
        """The planned tip angle, rate and acceleration at t of the move under way."""
        cur = self._current(t)
        if cur is None:
            return self.hold, 0.0, 0.0
        t0, r = cur
        return r(t - t0)

    def envelope(self, horizon: float = 20.0, dt: float = 0.001) -> tuple[float, float, float]:
        """(lowest angle, highest angle, highest speed) over the sequence's moves.

        Parameters
        ----------
        horizon : float
            Not used (each move's plan is scanned whole).
        dt : float
            Not used.
        """
        lo = hi = self.hold
        v = 0.0
        for _, r in self.moves:
            a, b, s = r.envelope()
            lo, hi, v = min(lo, a), max(hi, b), max(v, s)
        return lo, hi, v
