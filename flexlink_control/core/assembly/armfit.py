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
import time
from dataclasses import dataclass

import numpy as np

from flexlink_control.core.assembly.builder import build_controller, build_design
from flexlink_control.core.errors import ConfigError, DesignError
from flexlink_control.core.parameters.config import ControllerConfig
from flexlink_control.core.planning.adaptive import (
    SCALE_GRID,
    ScaleEstimate,
    branch_plan,
    estimate_scale,
    fit_costs,
)
from flexlink_control.core.planning.plan import Plan, PlanError
from flexlink_control.core.planning.reference import PlannedReference

__all__ = [
    "FITTED_DELAYS",
    "OBSERVER_EXPONENTS",
    "PAYLOAD_GRID",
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

#: The tip masses [kg] compared with the frequency scales on a model from the link's physics
#: (an unknown payload: its inertia and mode shapes, not only its frequencies).
PAYLOAD_GRID = tuple(round(0.01 * i, 3) for i in range(11))


def _with_payload(cfg: ControllerConfig, m: float) -> ControllerConfig:
    """``cfg`` with ``m`` [kg] more at the tip (a physical model)."""
    return dataclasses.replace(cfg, model=dataclasses.replace(cfg.model, m_p=cfg.model.m_p + m))


#: The observer time scalings tried at the switch, in turn (:func:`scaled_config`): the first
#: whose design passes every check the config requires is taken. N moved with the frequencies
#: (1) passes on Table 1 from x 0.8 to x 1.2; the physical link's hub-damping check needs 1.5 at
#: x 0.85..0.9 (docs/design.md).
OBSERVER_EXPONENTS = (1.0, 1.5, 2.0, 0.5, 0.0)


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
    estimate: ScaleEstimate | None = None
    #: the arm the rest was planned for (words); its tip mass [kg] when a payload fitted better
    #: than a frequency scale; the damping ratio when another fitted better
    arm: str | None = None
    payload: float | None = None
    zeta: float | None = None
    #: the fit's residual [rad^2] at the refined scale and at the refined tip mass
    fit_costs: dict | None = None
    observer_exponent: float | None = None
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
    """(config, design, observer exponent) of the arm's config with the first observer scaling
    whose design passes its checks; ``ratio`` the arm's first frequency over the design model's.
    """
    exps = OBSERVER_EXPONENTS if _scalable(cfg.observer) else (0.0,)
    why = None
    for e in exps:
        c = _moved_observer(arm, ratio**e) if e else arm
        try:
            design = build_design(c)
        except DesignError as exc:
            why = why or exc
            continue
        return c, design, e
    raise DesignError(f"no observer scaling passes the checks on {words}: {why}")


@functools.lru_cache(maxsize=64)
def _modal(model, n: int):
    """``model.modal(n)``, kept (a physical model's modes are a root search: a fit compares the
    same grid of tip masses every time; the planner process's rehearsal fills it).
    """
    return model.modal(n)


def _payload_fit(cfg: ControllerConfig, plan: Plan, yc, yt, u, delays):
    """(cost, mass, its config) of the best tip mass of :data:`PAYLOAD_GRID` (refined between
    them), or None for a model without the link's physics.
    """
    if cfg.model.source != "physics":
        return None
    models = [_modal(_with_payload(cfg, m).model, plan.modes) for m in PAYLOAD_GRID]
    costs, _ = fit_costs(models, plan.dt, yc, yt, u, delays)
    i = int(np.argmin(costs))
    m = PAYLOAD_GRID[i]
    if 0 < i < len(PAYLOAD_GRID) - 1:
        a, b, c = costs[i - 1 : i + 2]
        den = a - 2.0 * b + c
        if den > 0.0:
            m += float(0.5 * (a - c) / den) * (PAYLOAD_GRID[1] - PAYLOAD_GRID[0])
    return float(costs[i]), m, _with_payload(cfg, m)


def _fit_arm(cfg: ControllerConfig, plan: Plan, yc, yt, u, delays, grid) -> Replanned:
    """The arm that fits the samples best (no law yet): a frequency scale at the fitted damping,
    or a tip mass where one fits better.
    """
    dt, n = plan.dt, plan.modes
    est = estimate_scale(plan.modal, dt, yc, yt, u, grid, delays=delays)
    # the damping at that scale, then the scale again at that damping
    zs = [dataclasses.replace(plan.modal, zeta=z) for z in ZETA_GRID]
    costs, _ = fit_costs(
        [m.with_frequency_scale(est.scale) for m in zs], dt, yc, yt, u, (est.delay,)
    )
    zeta = ZETA_GRID[int(np.argmin(costs))]
    base, fitted_zeta = cfg, None
    if not np.allclose(zeta, plan.modal.zeta):
        modal = dataclasses.replace(plan.modal, zeta=zeta)
        again = estimate_scale(modal, dt, yc, yt, u, grid, delays=(est.delay,))
        if float(np.min(again.costs)) < float(np.min(est.costs)):
            est, fitted_zeta = again, zeta
            base = dataclasses.replace(cfg, model=dataclasses.replace(cfg.model, zeta=zeta))
    arm = scaled_config(base, est.scale)
    out = Replanned(None, estimate=est, zeta=fitted_zeta)
    out.arm = f"the arm at x {est.scale:.4g}" + (
        f", damping {fitted_zeta:g}" if fitted_zeta is not None else ""
    )
    payload = _payload_fit(cfg, plan, yc, yt, u, delays)
    if payload is not None:  # the two refined estimates compared on the same fit
        d = (est.delay,)
        c_scale = fit_costs([_modal(arm.model, n)], dt, yc, yt, u, d)[0][0]
        c_mass = fit_costs([_modal(payload[2].model, n)], dt, yc, yt, u, d)[0][0]
        out.fit_costs = {"scale": float(c_scale), "payload": float(c_mass)}
        if c_mass < c_scale:
            out.payload, arm = payload[1], payload[2]
            out.arm = f"the arm with a {payload[1]:.3g} kg tip mass"
    out.design = arm  # (the arm's config until its design is made)
    return out


def replan(
    cfg: ControllerConfig,
    plan: Plan,
    theta_c,
    theta_t,
    u,
    *,
    reported: bool,
    n_switch: int,
    delay_periods: int = 0,
    grid=SCALE_GRID,
) -> Replanned:
    """The rest of ``plan`` for the arm the samples show, to be switched in at sample
    ``n_switch``.

    The arm is fitted to the samples (:func:`~flexlink_control.core.planning.adaptive.
    estimate_scale`, the damping, a tip mass); the remainder is the minimum-time move to rest of
    that arm from the state the plan's first ``n_switch`` torques leave it in
    (:func:`~flexlink_control.core.planning.adaptive.branch_plan`: the prediction for the moment
    of the switch); its law is FO-SMC of the design for that arm, stepped through the samples
    given (but not beyond ``n_switch - 1``). A design or a remainder that cannot be made is a
    :attr:`Replanned.fallback`, not an error.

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
        The sample the remainder takes over at (n <= n_switch < the plan's length).
    delay_periods : int
        The law's timing contract (``control.delay_periods``).
    grid : sequence of float
        The frequency scales compared.
    """
    t0 = time.perf_counter()
    yc, yt, uu = (np.asarray(v, dtype=float) for v in (theta_c, theta_t, u))
    n = uu.size
    if not n < plan.u.size or not n <= n_switch < plan.u.size:
        raise ConfigError(
            f"the switch must come after the {n} samples fitted and before the plan's end "
            f"({plan.u.size}); got {n_switch}"
        )
    out = _fit_arm(cfg, plan, yc, yt, uu, (0,) if reported else FITTED_DELAYS, grid)
    arm = out.design
    modal = _modal(arm.model, plan.modes)
    try:
        branch = branch_plan(plan, modal, int(n_switch))
        acfg, design, out.observer_exponent = _fitted_design(
            cfg, arm, float(modal.omega[0] / plan.modal.omega[0]), out.arm
        )
    except (DesignError, PlanError) as exc:  # the plan as made goes on
        out.design, out.fallback = None, str(exc)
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
