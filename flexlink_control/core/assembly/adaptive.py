"""FO-SMC for a planned move on an arm whose frequencies are off the design model: the plan's
torques open loop for its first samples, the arm's frequency scale estimated from them
(:func:`~flexlink_control.core.planning.adaptive.estimate_scale`), the rest of the move planned
for that scale (:func:`~flexlink_control.core.planning.adaptive.branch_plan`), and FO-SMC of the
design for the scaled model tracking it, its observer run through the samples so far.

An offline law (the loop of ``flexlink simulate`` and the studies): the estimate, the
remainder's LP and the scaled design take a few tenths of a second at the switch, which a 1 kHz
loop cannot spend in one period (docs/design.md, "Moves on an arm 10 % off").
"""

from __future__ import annotations

import dataclasses

import numpy as np

from flexlink_control.core.assembly import build_controller, build_design
from flexlink_control.core.errors import ConfigError, DesignError
from flexlink_control.core.laws.controller import StepResult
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

__all__ = ["AdaptiveMove", "OBSERVER_EXPONENTS", "scaled_config"]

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


class AdaptiveMove:
    """A planned move re-planned for the arm's frequency scale (module docstring).

    Steps as :class:`~flexlink_control.core.laws.controller.FOSMC` does (``reset``, ``step``); the
    reference handed to :meth:`step` is not used: the law runs its plan from its first step.

    Parameters
    ----------
    cfg : ControllerConfig
        The controller config of the design model (its surface and observer gains are used for
        the scaled model too).
    plan : Plan
        The move, made for the design model's arm (``flexlink plan``).
    identify : float
        Seconds of the plan run open loop before the estimate (0 < identify < the plan).
    grid : sequence of float
        The frequency scales compared (:data:`SCALE_GRID`).
    """

    accepts_effort = True

    def __init__(
        self,
        cfg: ControllerConfig,
        plan: Plan,
        *,
        identify: float = 0.2,
        grid=SCALE_GRID,
    ) -> None:
        n = int(round(identify / plan.dt))
        if not n > 0:
            raise ConfigError(f"the identification must last a period or more; got {identify!r} s")
        if abs(plan.dt - cfg.dt) > 1e-12:
            raise ConfigError(f"the plan is at {1 / plan.dt:g} Hz, the law at {cfg.rate_hz:g} Hz")
        self.cfg, self.plan, self.n_identify, self.grid = cfg, plan, n, tuple(grid)
        self.dt = plan.dt
        self.u_max = cfg.control.u_max
        #: the estimate, the scaled design, the remainder and the law after the switch (with
        #: :attr:`fallback` set: the design model's own, on the plan as made)
        self.estimate: ScaleEstimate | None = None
        self.design = None
        self.branch: Plan | None = None
        self._law = None
        self._ref = None
        self.reset()

    def reset(self, y=None) -> None:
        """Forget the move: the next step is its first.

        Parameters
        ----------
        y : (float, float), optional
            Not used (the laws start from the measurements of the move's steps); for the
            signature of :meth:`FOSMC.reset <flexlink_control.core.laws.controller.FOSMC.reset>`.
        """
        self._k = 0
        self._yc: list[float] = []
        self._yt: list[float] = []
        self._u: list[float] = []
        self._last = 0.0
        self._reported = False
        self.estimate = self.design = self.branch = None
        self._law = self._ref = None
        #: why the move went on as planned after the estimate (the scaled design did not pass
        #: its checks, or no remainder was found), or None
        self.fallback: str | None = None
        #: the power of the scale the observer's N was moved by (:data:`OBSERVER_EXPONENTS`)
        self.observer_exponent: float | None = None
        #: the arm the rest of the move was planned for (words), and its tip mass [kg] when a
        #: payload fitted better than a frequency scale
        self.arm: str | None = None
        self.payload: float | None = None
        #: the fit's residual [rad^2] at the refined scale and tip mass, when both were fitted
        self.fit_costs: dict | None = None
        #: the damping ratio fitted, when another of :data:`ZETA_GRID` fitted better
        self.zeta: float | None = None

    @property
    def scale(self) -> float | None:
        """The estimated frequency scale (None before the switch)."""
        return None if self.estimate is None else self.estimate.scale

    def _design(self, arm: ControllerConfig, ratio: float):
        """(config, design) of the arm's config with the first observer scaling whose design
        passes its checks; ``ratio`` the arm's first frequency over the design model's.
        """
        exps = OBSERVER_EXPONENTS if _scalable(self.cfg.observer) else (0.0,)
        why = None
        for e in exps:
            cfg = _moved_observer(arm, ratio**e) if e else arm
            try:
                design = build_design(cfg)
            except DesignError as exc:
                why = why or exc
                continue
            self.observer_exponent = e
            return cfg, design
        raise DesignError(f"no observer scaling passes the checks on {self.arm}: {why}")

    def _payload(self, y_c, y_t, u, delays):
        """(cost, mass, its config) of the best tip mass of :data:`PAYLOAD_GRID` (refined
        between them), or None for a model without the link's physics.
        """
        if self.cfg.model.source != "physics":
            return None
        n = self.plan.modes
        cfgs = [_with_payload(self.cfg, m) for m in PAYLOAD_GRID]
        costs, _ = fit_costs([c.model.modal(n) for c in cfgs], self.dt, y_c, y_t, u, delays)
        i = int(np.argmin(costs))
        m = PAYLOAD_GRID[i]
        if 0 < i < len(PAYLOAD_GRID) - 1:
            a, b, c = costs[i - 1 : i + 2]
            den = a - 2.0 * b + c
            if den > 0.0:
                m += float(0.5 * (a - c) / den) * (PAYLOAD_GRID[1] - PAYLOAD_GRID[0])
        return float(costs[i]), m, _with_payload(self.cfg, m)

    def _switch(self) -> None:
        """The estimate, the remainder planned for it and its law, caught up to now."""
        # the torques as reported acted; as this law sent them, late by a transport delay the
        # loop may not have been told of (fitted)
        delays = (0,) if self._reported else FITTED_DELAYS
        yc, yt, u = self._yc, self._yt, self._u[: len(self._yc) - 1]
        est = estimate_scale(self.plan.modal, self.dt, yc, yt, u, self.grid, delays=delays)
        # the damping at that scale, then the scale again at that damping
        n = self.plan.modes
        zs = [dataclasses.replace(self.plan.modal, zeta=z) for z in ZETA_GRID]
        costs, _ = fit_costs(
            [m.with_frequency_scale(est.scale) for m in zs], self.dt, yc, yt, u, (est.delay,)
        )
        zeta = ZETA_GRID[int(np.argmin(costs))]
        base = self.cfg
        if not np.allclose(zeta, self.plan.modal.zeta):
            modal = dataclasses.replace(self.plan.modal, zeta=zeta)
            again = estimate_scale(modal, self.dt, yc, yt, u, self.grid, delays=(est.delay,))
            if float(np.min(again.costs)) < float(np.min(est.costs)):
                est = again
                self.zeta = zeta
                base = dataclasses.replace(
                    self.cfg, model=dataclasses.replace(self.cfg.model, zeta=zeta)
                )
        self.estimate = est
        arm = scaled_config(base, est.scale)
        self.arm = f"the arm at x {est.scale:.4g}" + (
            f", damping {self.zeta:g}" if self.zeta is not None else ""
        )
        payload = self._payload(yc, yt, u, delays)
        if payload is not None:  # the two refined estimates compared on the same fit
            d = (est.delay,)
            c_scale = fit_costs([arm.model.modal(n)], self.dt, yc, yt, u, d)[0][0]
            c_mass = fit_costs([payload[2].model.modal(n)], self.dt, yc, yt, u, d)[0][0]
            self.fit_costs = {"scale": float(c_scale), "payload": float(c_mass)}
        if payload is not None and self.fit_costs["payload"] < self.fit_costs["scale"]:
            self.payload = payload[1]
            arm = payload[2]
            self.arm = f"the arm with a {payload[1]:.3g} kg tip mass"
        n = self.plan.modes
        modal = arm.model.modal(n)
        try:
            branch = branch_plan(self.plan, modal, self.n_identify)
            cfg, design = self._design(arm, float(modal.omega[0] / self.plan.modal.omega[0]))
        except (DesignError, PlanError) as exc:  # the plan as made, with the design as given
            self._follow(self.plan, self.cfg, build_design(self.cfg), str(exc))
            return
        self._follow(branch, cfg, design)

    def _follow(self, branch: Plan, cfg: ControllerConfig, design, why: str | None = None):
        """FO-SMC of ``design`` tracking ``branch`` from now, its observer run through the
        samples so far; ``why`` the move is tracked as planned (:attr:`fallback`), if it is.
        """
        self.fallback = why
        planned = dataclasses.replace(
            cfg, reference=dataclasses.replace(cfg.reference, mode="planned")
        )
        law = build_controller(design, planned)
        ref = PlannedReference(branch, design)
        law.reset()
        for j in range(len(self._yc) - 1):  # its observer through the samples so far
            law.step(
                self._yc[j],
                self._yt[j],
                *ref.full(j * self.dt),
                effort=self._u[j - 1] if j else None,
            )
        self.design, self.branch, self._law, self._ref = design, branch, law, ref

    def step(
        self, theta_c: float, theta_t: float, *ref, effort: float | None = None
    ) -> StepResult:
        """One step: the plan's torque until the switch, then the scaled design's law.

        Parameters
        ----------
        theta_c, theta_t : float
            The measured hub and tip angles [rad].
        *ref
            The caller's reference (not used).
        effort : float, optional
            The torque that acted over the period that ended at this measurement (default: the
            last one this law gave).
        """
        k = self._k
        self._k = k + 1
        acted = self._last if effort is None else float(effort)
        self._reported = self._reported or effort is not None
        if k > 0:
            self._u.append(acted)
        self._yc.append(float(theta_c))
        self._yt.append(float(theta_t))
        if self._law is None and k == 0 and self.n_identify >= self.plan.u.size:
            self._follow(
                self.plan,
                self.cfg,
                build_design(self.cfg),
                f"the move ({self.plan.horizon:g} s) is not longer than the identification "
                f"({self.n_identify * self.dt:g} s): tracked as planned",
            )
        if self._law is None and k == self.n_identify:
            self._switch()
        if self._law is None:
            u = float(np.clip(self.plan.u[k], -self.u_max, self.u_max))
            r = StepResult(u=u, u_applied=u, sigma=0.0, g0=0.0, g1=0.0)
        else:
            r = self._law.step(
                theta_c, theta_t, *self._ref.full(k * self.dt), effort=acted if k else None
            )
        self._last = r.u_applied
        return r
