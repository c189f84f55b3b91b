"""The fit of the re-planned move (:class:`~flexlink_control.core.assembly.adaptive.AdaptiveMove`):
from the samples of a move's first part, which arm it drives (a frequency scale, the modes'
damping, or a tip mass the design does not know), the rest of the move planned for that arm from
the moment it will be switched in, and FO-SMC of the design for that arm, its observer run
through the samples so far.

:func:`replan` is a job: a function of picklable arguments and result, run in the loop's own
thread offline and in fo_smc's planner process live (a few tenths of a second: its least-squares
fits, the remainder's LP and the design's checks), so that the loop never waits for it.
"""

from __future__ import annotations

import dataclasses
import functools
import math
import time
from dataclasses import dataclass

import numpy as np

from flexlink_control.core.assembly.builder import build_controller, build_design
from flexlink_control.core.errors import ConfigError, DesignError
from flexlink_control.core.model.statespace import state_space
from flexlink_control.core.parameters.config import ControllerConfig
from flexlink_control.core.planning.adaptive import (
    COARSE_MASSES,
    COARSE_SCALES,
    ArmEstimate,
    _late,
    arm_costs,
    branch_plan,
    fit_arm,
    fitted_start,
    refine_arm,
)
from flexlink_control.core.planning.plan import Plan, PlanError
from flexlink_control.core.planning.reference import PlannedReference

__all__ = [
    "FITTED_DELAYS",
    "OBSERVER_EXPONENTS",
    "Replanned",
    "ZETA_GRID",
    "planned_law",
    "replan",
    "scaled_config",
]

#: The transport delays [periods] the estimate fits when the driver reports no effort.
FITTED_DELAYS = (0, 1, 2)


def scaled_config(cfg: ControllerConfig, scale: float, observer_exponent: float = 0.0):
    """``cfg`` for the arm with every frequency times ``scale``: a table model's omegas, a
    physical model's EI (omega ~ sqrt(EI)); the same surface, observer gains and checks, with
    the observer's N (continuous time, given) times ``scale ** observer_exponent`` (its poles
    moved with the arm's frequencies).

    Parameters
    ----------
    cfg : ControllerConfig
        The controller config.
    scale : float
        The frequency scale (> 0).
    observer_exponent : float
        The power of ``scale`` the observer's N is multiplied by (0: N as given).
    """
    if not scale > 0.0:
        raise ConfigError(f"the frequency scale must be positive; got {scale!r}")
    mc = cfg.model
    if mc.source == "physics":
        model = dataclasses.replace(mc, EI=mc.EI * scale * scale)
    else:
        model = dataclasses.replace(mc, omega=tuple(w * scale for w in mc.omega))
    out = dataclasses.replace(cfg, model=model)
    if observer_exponent:
        ob = cfg.observer
        if not _scalable(ob):
            raise ConfigError(
                "only a given continuous-time N, with G, D, H, T derived, can be scaled"
            )
        out = _moved_observer(out, scale**observer_exponent)
    return out


def _moved_observer(cfg: ControllerConfig, k: float) -> ControllerConfig:
    """``cfg`` with the observer's N times ``k``."""
    ob = cfg.observer
    return dataclasses.replace(cfg, observer=dataclasses.replace(ob, N=tuple(k * v for v in ob.N)))


def _scalable(ob) -> bool:
    """Whether the observer's N can be moved with the arm (given in continuous time, the rest
    derived).
    """
    return ob.time_domain == "continuous" and bool(ob.N) and not (ob.G or ob.D or ob.H or ob.T)


#: The damping ratios compared at the estimated scale (every mode alike).
ZETA_GRID = (0.01, 0.02, 0.03, 0.05, 0.07, 0.1)


def _with_payload(cfg: ControllerConfig, m: float) -> ControllerConfig:
    """``cfg`` with ``m`` [kg] more at the tip (a physical model)."""
    return dataclasses.replace(cfg, model=dataclasses.replace(cfg.model, m_p=cfg.model.m_p + m))


#: The observer time scalings tried at the switch, in turn (:func:`scaled_config`): the first
#: whose design passes every check the config requires is taken. N moved with the frequencies
#: (1) passes on Table 1 from x 0.8 to x 1.2; the physical link's hub-damping check needs 1.5 at
#: x 0.85..0.9, and 2 or more with a tip mass of 0.03 kg or more (docs/design.md).
OBSERVER_EXPONENTS = (1.0, 1.5, 2.0, 3.0, 0.5, 0.0)


@dataclass
class Replanned:
    """What :func:`replan` found: the law and the reference of the rest of the move, or why the
    move goes on as planned (:attr:`fallback`), and the arm fitted.
    """

    #: why the plan as made goes on (the scaled design failed its checks, no remainder was
    #: found, the move is too short), or None
    fallback: str | None
    #: FO-SMC of the fitted arm's design, stepped through the samples before :attr:`next_sample`
    law: object = None
    reference: PlannedReference | None = None
    design: object = None
    branch: Plan | None = None
    estimate: ArmEstimate | None = None
    #: the arm the rest was planned for (words); its tip mass [kg] when a payload fitted better
    #: than a frequency scale; the damping ratio when another fitted better
    arm: str | None = None
    payload: float | None = None
    zeta: float | None = None
    #: the fit's least residuals [rad^2]: of the scale alone (no tip mass), of the tip mass alone
    #: (scale 1; None on a table model), of the two together
    fit_costs: dict | None = None
    observer_exponent: float | None = None
    #: what the design for the arm fitted does not meet (it was taken all the same), or None
    warning: str | None = None
    #: the sample the rest is switched in at (the slot the job chose)
    switch_at: int | None = None
    #: the plan as made kept, as it settles the arm fitted sooner (:attr:`fallback` says so):
    #: its law takes over at :attr:`switch_at`, as the prediction had it
    keep: bool = False

    #: the arm fitted's config, where the rest is switched in or the plan as made kept for it
    #: (:func:`~flexlink_control.core.assembly.fitguards.fitted_guards`: the loop's guards for it)
    arm_config: ControllerConfig | None = None
    #: the first sample the law has not yet been stepped through
    next_sample: int = 0
    #: the job's own time [s]
    seconds: float = 0.0

    @property
    def scale(self) -> float | None:
        """The estimated frequency scale."""
        return None if self.estimate is None else self.estimate.scale


def planned_law(cfg: ControllerConfig, design, delay_periods: int):
    """FO-SMC of ``design`` for a planned reference, at ``delay_periods``.

    Parameters
    ----------
    cfg : ControllerConfig
        The config (its control settings).
    design : Design
        The verified design.
    delay_periods : int
        The driver's timing contract.
    """
    planned = dataclasses.replace(
        cfg, reference=dataclasses.replace(cfg.reference, mode="planned")
    )
    law = build_controller(design, planned)
    law.set_delay_periods(int(delay_periods))
    return law


def _fitted_design(cfg: ControllerConfig, arm: ControllerConfig, ratio: float, words: str):
    """(config, design, observer exponent, a warning or None) of the arm's config with the first
    observer scaling whose design passes its checks (with a surface ``auto`` re-optimised for the
    arm, then as given); ``ratio`` the arm's first frequency over the design model's.

    The hub-damping check (``verify.require_friction_stable``) is judged on the arm fitted, for
    the design as given too: where no scaling passes it and the design as given, on this arm,
    fails it by as much or more, the scaling that fails it least is taken (with every other
    check passed), said in the warning; the plan as made would run that arm on a design no better
    by the same check.
    """
    exps = OBSERVER_EXPONENTS if _scalable(cfg.observer) else (0.0,)
    if ratio < 1.0 and len(exps) > 1:  # a slower arm: the faster observers first (design.md)
        exps = tuple(e for e in exps if e > 1.0) + tuple(e for e in exps if e <= 1.0)
    strict = cfg.verify.require_friction_stable
    why, near = None, None
    arms = [arm]
    if cfg.surface.mode == "auto":  # then the surface as given (not re-optimised for the arm)
        gam = tuple(float(v) for v in _given(cfg).surface.Gamma[0])
        arms.append(
            dataclasses.replace(
                arm, surface=dataclasses.replace(arm.surface, mode="given", gamma=gam)
            )
        )
    for a, e in ((a, e) for a in arms for e in exps):
        c = _moved_observer(a, ratio**e) if e else a
        try:  # the hub-damping scan is made either way; judged here
            design = build_design(_without_friction_check(c) if strict else c)
        except DesignError as exc:
            why = why or exc
            continue
        if not strict or design.friction_scan.stable:
            return c, design, e, None
        if near is None or design.friction_scan.worst < near[1].friction_scan.worst:
            near = (c, design, e)
    if near is not None:
        given = _given_on(cfg, arm)
        c, design, e = near
        worst = design.friction_scan.worst
        if given >= worst:
            return (
                c,
                design,
                e,
                (
                    f"no observer scaling passes the hub-damping check on {words}: the "
                    f"least unstable has spectral radius {worst:.6g} with heavy hub damping, "
                    f"the design as given {given:.6g} on this arm; taken"
                ),
            )
        why = why or DesignError(
            f"the hub-damping check fails (spectral radius {worst:.6g}; the design as given "
            f"{given:.6g} on this arm)"
        )
    raise DesignError(f"no observer scaling passes the checks on {words}: {why}")


def _without_friction_check(c: ControllerConfig) -> ControllerConfig:
    return dataclasses.replace(
        c, verify=dataclasses.replace(c.verify, require_friction_stable=False)
    )


@functools.lru_cache(maxsize=4)
def _given(cfg: ControllerConfig):
    """The design as given (kept: the fits of one move's config share it)."""
    return build_design(cfg)


def _given_on(cfg: ControllerConfig, arm: ControllerConfig) -> float:
    """The worst spectral radius of the design as given with the hub damping scanned, on the
    arm ``arm`` (its truth modes) in place of the design model's.
    """
    from flexlink_control.core.design.analysis import hub_damping_scan, hub_damping_truths

    md = _modal(arm.model, max(cfg.verify.truth_modes, cfg.design_modes))
    damped = hub_damping_truths(state_space(md), cfg.dt, float(md.J * md.omega[0]))
    return hub_damping_scan(_given(cfg).observer, damped).worst


@functools.lru_cache(maxsize=64)
def _modal(model, n: int):
    """``model.modal(n)``, kept (a physical model's modes are a root search: a fit compares the
    same grid of tip masses every time; the planner process's rehearsal fills it).
    """
    return model.modal(n)


def _fit_arm(cfg: ControllerConfig, plan: Plan, yc, yt, u, delays, grid):
    """(what was found, the arm's config): the arm that fits the samples best (no law yet): its
    frequency scale and, on a model of the link's physics, its tip mass, fitted jointly on both
    channels (:func:`~flexlink_control.core.planning.adaptive.fit_arm`), then the modes' damping
    there.
    """
    dt, n = plan.dt, plan.modes
    phys = cfg.model.source == "physics"

    def at(m: float, c: ControllerConfig = cfg):
        return _modal(_with_payload(c, m).model, n) if phys else _modal(c.model, n)

    est = fit_arm(at, dt, yc, yt, u, grid, COARSE_MASSES if phys else (0.0,), delays)
    # the damping at that arm, then the three together to the residual's minimum
    zs = [
        dataclasses.replace(at(est.mass), zeta=z).with_frequency_scale(est.scale)
        for z in ZETA_GRID
    ]
    costs, _ = arm_costs(zs, dt, yc, yt, u, (est.delay,))
    est, zeta = _refined(est, ZETA_GRID[int(np.argmin(costs))], at, dt, yc, yt, u, phys)
    base = dataclasses.replace(cfg, model=dataclasses.replace(cfg.model, zeta=zeta))
    arm = scaled_config(_with_payload(base, est.mass) if phys else base, est.scale)
    mass = est.mass if phys and est.mass >= 0.0005 else None
    words = f"the arm at x {est.scale:.4g}"
    if mass is not None:
        words += f" with a {mass:.3g} kg tip mass"
    words += f", damping {zeta:.2g}"
    out = Replanned(None, estimate=est, zeta=zeta, payload=mass, arm=words)
    grid_s = np.asarray(est.scales)
    one = int(np.argmin(np.abs(grid_s - 1.0)))
    out.fit_costs = {  # what the data say of the simpler arms: the scale alone, the mass alone
        "scale": float(est.costs[0].min()),
        "payload": float(est.costs[:, one].min()) if phys else None,
        "joint": est.cost,
    }
    return out, arm


#: The bounds of the continuous fit (:func:`_refined`): the scale within the grid, the damping
#: ratio, the tip mass within the grid [kg]; and each one's typical size.
ZETA_BOUNDS = (0.001, 0.3)
TYPICAL = {"scale": 0.01, "zeta": 0.01, "mass": 0.005}
#: Residuals [rad^2] below this are rounding (0.05 urad rms over 400 samples).
COST_FLOOR = 1e-12
#: A coordinate of the arm's start is the fitted one where it differs from the plan's by more
#: than this many of its standard errors (the plan's, at rest, otherwise: a start the samples
#: cannot tell from the plan's is the plan's).
START_SIGMAS = 3.0


def _refined(est: ArmEstimate, zeta: float, at, dt: float, yc, yt, u, phys: bool):
    """(the estimate, the damping ratio) continued from the grid's best point and damping to the
    residual's minimum (:func:`~flexlink_control.core.planning.adaptive.refine_arm`), the scale
    and the tip mass within the grid; the grid's own where the continued fit fails.
    """
    lo = [est.scales[0], ZETA_BOUNDS[0]] + ([est.masses[0]] if phys else [])
    hi = [est.scales[-1], ZETA_BOUNDS[1]] + ([est.masses[-1]] if phys else [])
    size = [TYPICAL["scale"], TYPICAL["zeta"]] + ([TYPICAL["mass"]] if phys else [])

    def model_of(p):
        md = at(float(p[2]) if phys else 0.0)
        return dataclasses.replace(md, zeta=float(p[1])).with_frequency_scale(float(p[0]))

    start = [est.scale, zeta] + ([est.mass] if phys else [])
    try:
        r = refine_arm(model_of, dt, yc, yt, u, start, lo, hi, size, delay=est.delay)
    except (np.linalg.LinAlgError, ValueError, ConfigError):
        return est, zeta
    # (no worse than the grid's point: on noise-free samples of an arm on a grid point both are
    # at rounding level, where the grid's cost is clipped at 0)
    if not (np.all(np.isfinite(r.params)) and r.cost <= est.cost + COST_FLOOR):
        return est, zeta
    s, z = float(r.params[0]), float(r.params[1])
    m = float(r.params[2]) if phys else 0.0
    edge = bool(np.isclose(s, lo[0]) or np.isclose(s, hi[0]) or (phys and np.isclose(m, hi[2])))
    refined = dataclasses.replace(
        est,
        scale=s,
        mass=m,
        cost=r.cost,
        scale_std=float(r.std[0]),
        mass_std=float(r.std[2]) if phys else math.inf,
        zeta=z,
        zeta_std=float(r.std[1]),
        at_edge=edge,
    )
    return refined, z


#: The remainder's LP and the catch-up, per second the fit and the design took (measured: the LP
#: 0.10 s after 0.07 s of fit and design; 1.5 missed its slot under load by 14 ms once), and
#: the time [s] a result takes to reach the loop: the job's guess of its own time left.
SLOT_MARGIN = 0.05
LP_PER_FIT = 2.0


def _slot(slots, started, spent: float, n: int, dt: float) -> int:
    """The first of ``slots`` the job can still make: its sample's time after sample ``n``
    beyond the time already gone (the loop's clock since ``started``) and the LP's guess
    (:data:`LP_PER_FIT` times ``spent``, and :data:`SLOT_MARGIN`); the last slot when none;
    the first without
    ``started``.
    """
    if started is None:
        return slots[0]
    ready = time.monotonic() - started + LP_PER_FIT * spent + SLOT_MARGIN
    for s in slots:
        if (s - n) * dt >= ready:
            return s
    return slots[-1]


#: Settled: the tip within this of the target [rad] and staying (docs/design.md's settling), judged
#: over :data:`STAY` [s] beyond the remainder's end in the prediction of the plan as made.
SETTLED, STAY = 1e-3, 0.3


class _AsMade:
    """The plan as made on the arm fitted (noise-free), as the loop runs it on a fallback: the
    plan's torques open loop to the switch, then FO-SMC of the design as given tracking it (its
    observer stepped through every sample: the identification's as measured, the rest as the
    arm's model answers). It predicts whether the plan as made settles the arm sooner than the
    remainder would: on an arm the design as given tracks well, a remainder planned from a point
    well into the move can take longer than the plan corrected in flight.
    """

    def __init__(self, cfg, plan: Plan, modal, yc, yt, u, delay: int, n_switch: int, start):
        """``u``: the torques the loop recorded (its efforts); ``start``: (the arm's fitted
        initial state, the torques that acted on it).
        """
        given = _given(cfg)
        self.plan, self.n_switch = plan, n_switch
        self.law, self.ref = planned_law(cfg, given, delay), PlannedReference(plan, given)
        ss = state_space(modal)
        self.Ad, Bd = ss.discretize(plan.dt)
        self.b, self.C, self.tip = Bd[:, 0], ss.C, ss.tip_row
        x = np.array(start[0], dtype=float)
        for v in start[1]:
            x = self.Ad @ x + self.b * v
        self.law.reset()
        dt = plan.dt
        for j in range(len(u) + 1):
            r = self.law.step(yc[j], yt[j], *self.ref.full(j * dt), effort=u[j - 1] if j else None)
        lim = float(plan.u_limit)  # (zero after the plan's end)
        pad = np.zeros(max(n_switch + 1 - plan.u.size, 0))
        self.open = np.clip(np.concatenate([plan.u, pad]), -lim, lim)
        #: the commands in flight (``delay`` periods of them: the plan's sent before the fit)
        self.queue = [float(self.open[j]) for j in range(len(u) - max(int(delay), 0), len(u))]
        self.x, self.k, self.cmd = x, len(u), r.u_applied

    def settles(self, k_end: int) -> int | None:
        """The sample from which the tip stays within :data:`SETTLED` of the target up to
        ``k_end``, or None.
        """
        Ad, b, C, tip, dt = self.Ad, self.b, self.C, self.tip, self.plan.dt
        target, x, cmd = self.plan.target, self.x, self.cmd
        last = self.k  # the last sample beyond it (those of the fit not judged)
        for k in range(self.k, k_end):
            self.queue.append(cmd if k >= self.n_switch else float(self.open[k]))
            acted = self.queue.pop(0)
            x = Ad @ x + b * acted
            if abs(float(tip @ x) - target) > SETTLED:
                last = k + 1
            y = C @ x
            r = self.law.step(float(y[0]), float(y[1]), *self.ref.full((k + 1) * dt), effort=acted)
            cmd = r.u_applied
        return None if last >= k_end else last + 1

    def sooner(self, branch: Plan, words: str) -> str | None:
        """Why the plan as made goes on (it settles the arm, staying :data:`STAY` beyond the
        remainder's end, before the remainder does: its tip as planned), else None.
        """
        beyond = np.flatnonzero(np.abs(branch.x @ self.tip - self.plan.target) > SETTLED)
        rest = int(beyond[-1]) + 1 if beyond.size else 0
        at = self.settles(branch.u.size + int(round(STAY / self.plan.dt)))
        if at is None or at >= rest:
            return None
        return (
            f"the plan as made settles {words} sooner than the rest re-planned "
            f"({at * self.plan.dt:.3f} s against {rest * self.plan.dt:.3f} s predicted): kept"
        )


def replan(
    cfg: ControllerConfig,
    plan: Plan,
    theta_c,
    theta_t,
    u,
    *,
    reported: bool,
    n_switch: int | None = None,
    delay_periods: int = 0,
    grid=COARSE_SCALES,
    slots=None,
    started: float | None = None,
) -> Replanned:
    """The rest of ``plan`` for the arm the samples show, to be switched in at sample
    ``n_switch``.

    The arm is fitted to the samples (its frequency scale and tip mass on both channels,
    :func:`~flexlink_control.core.planning.adaptive.fit_arm`, then the damping); the remainder is
    the minimum-time move to rest of that arm from the state the plan's first ``n_switch`` torques
    leave it in (:func:`~flexlink_control.core.planning.adaptive.branch_plan`: the prediction for
    the moment of the switch); its law is FO-SMC of the design for that arm, stepped through the
    samples given (but not beyond ``n_switch - 1``). A design or a remainder that cannot be made is
    a :attr:`Replanned.fallback`, not an error.

    Parameters
    ----------
    cfg : ControllerConfig
        The controller config of the design model.
    plan : Plan
        The move as made.
    theta_c, theta_t : sequence of float, length n + 1
        The measured hub and tip angles of samples 0..n [rad].
    u : sequence of float, length n
        The torques that acted over periods 0..n-1 [N m].
    reported : bool
        Whether ``u`` is what the driver reported (else it is what the law sent, perhaps late by
        a transport delay the loop was not told of: :data:`FITTED_DELAYS` are fitted).
    n_switch : int
        The sample the remainder takes over at (n <= n_switch; after the plan's end, the arm is
        predicted without torque from its end to the switch); or ``slots``.
    slots : sequence of int, optional
        The samples it may take over at: the first, or with ``started`` the first the job can
        still make (:func:`_slot`: the loop's part of the move stays open loop until then).
    started : float, optional
        ``time.monotonic()`` when sample n was taken (the loop's clock; the same clock in every
        process of the machine); None: the first slot.
    delay_periods : int
        The law's timing contract (``control.delay_periods``).
    grid : sequence of float
        The frequency scales compared.
    """
    t0 = time.perf_counter()
    yc, yt, uu = (np.asarray(v, dtype=float) for v in (theta_c, theta_t, u))
    n = uu.size
    slots = sorted(int(v) for v in (slots or (n_switch,)))
    if not n < plan.u.size or not n <= slots[0]:
        raise ConfigError(
            f"the fit needs samples within the plan ({plan.u.size}) and the switch after them "
            f"({n}); got {slots[0]}"
        )
    out, arm = _fit_arm(cfg, plan, yc, yt, uu, (0,) if reported else FITTED_DELAYS, grid)
    modal = _modal(arm.model, plan.modes)
    try:
        acfg, design, out.observer_exponent, out.warning = _fitted_design(
            cfg, arm, float(modal.omega[0] / plan.modal.omega[0]), out.arm
        )
        n_switch = _slot(slots, started, time.perf_counter() - t0, n, plan.dt)
        out.switch_at = n_switch
        # where the samples say the arm started (deflected, moving: each coordinate the samples
        # tell from the plan's start beyond START_SIGMAS of its error), the torques that acted
        x0, sd, _ = fitted_start(modal, plan.dt, yc, yt, uu, out.estimate.delay)
        x0 = np.where(np.abs(x0 - plan.x[0]) > START_SIGMAS * sd, x0, plan.x[0])
        acted = _late(uu, out.estimate.delay)
        made = _AsMade(cfg, plan, modal, yc, yt, uu, delay_periods, int(n_switch), (x0, acted))
        if n_switch >= plan.u.size:  # a switch after the plan's end: no torque until then
            pad = np.zeros(n_switch + 1 - plan.u.size)
            plan = dataclasses.replace(plan, u=np.concatenate([plan.u, pad]))
        prefix = np.concatenate([acted, plan.u[n:n_switch]])
        branch = branch_plan(plan, modal, int(n_switch), x0=x0, prefix=prefix)
        out.fallback = made.sooner(branch, out.arm)
        out.keep = out.fallback is not None
    except (DesignError, PlanError) as exc:  # the plan as made goes on
        out.fallback = str(exc)
    if out.fallback is None or out.keep:
        out.arm_config = arm
    if out.fallback is not None:
        out.seconds = time.perf_counter() - t0
        return out
    law = planned_law(acfg, design, delay_periods)
    ref = PlannedReference(branch, design)
    law.reset()
    last = min(yc.size, int(n_switch))
    for j in range(last):  # its observer through the samples so far
        law.step(yc[j], yt[j], *ref.full(j * plan.dt), effort=uu[j - 1] if j else None)
    out.law, out.reference, out.design, out.branch = law, ref, design, branch
    out.next_sample = last
    out.seconds = time.perf_counter() - t0
    return out
