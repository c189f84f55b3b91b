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
from flexlink_control.core.config import ControllerConfig
from flexlink_control.core.controller import StepResult
from flexlink_control.core.errors import ConfigError, DesignError
from flexlink_control.core.planning.adaptive import (
    SCALE_GRID,
    ScaleEstimate,
    branch_plan,
    estimate_scale,
)
from flexlink_control.core.planning.plan import Plan, PlanError
from flexlink_control.core.planning.reference import PlannedReference

__all__ = ["AdaptiveMove", "scaled_config"]


def scaled_config(cfg: ControllerConfig, scale: float) -> ControllerConfig:
    """``cfg`` for the arm with every frequency times ``scale``: a table model's omegas, a
    physical model's EI (omega ~ sqrt(EI)); the same surface, observer gains and checks, except
    the hub-damping and one-period-delay checks (the shipped gains pass them on the nominal
    arm; on a scaled one they are reported by :attr:`AdaptiveMove.design`, not required).

    Parameters
    ----------
    cfg : ControllerConfig
        The controller config.
    scale : float
        The frequency scale (> 0).
    """
    if not scale > 0.0:
        raise ConfigError(f"the frequency scale must be positive; got {scale!r}")
    mc = cfg.model
    if mc.source == "physics":
        model = dataclasses.replace(mc, EI=mc.EI * scale * scale)
    else:
        model = dataclasses.replace(mc, omega=tuple(w * scale for w in mc.omega))
    verify = dataclasses.replace(
        cfg.verify, require_friction_stable=False, require_delay_stable=False
    )
    return dataclasses.replace(cfg, model=model, verify=verify)


class AdaptiveMove:
    """A planned move re-planned for the arm's frequency scale (module docstring).

    Steps as :class:`~flexlink_control.core.controller.FOSMC` does (``reset``, ``step``); the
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
        if not 0 < n < plan.u.size:
            raise ConfigError(
                f"the identification must be within the plan's {plan.horizon:g} s; "
                f"got {identify!r} s"
            )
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
            signature of :meth:`FOSMC.reset <flexlink_control.core.controller.FOSMC.reset>`.
        """
        self._k = 0
        self._yc: list[float] = []
        self._yt: list[float] = []
        self._u: list[float] = []
        self._last = 0.0
        self.estimate = self.design = self.branch = None
        self._law = self._ref = None
        #: why the move went on as planned after the estimate (the scaled design did not pass
        #: its checks, or no remainder was found), or None
        self.fallback: str | None = None

    @property
    def scale(self) -> float | None:
        """The estimated frequency scale (None before the switch)."""
        return None if self.estimate is None else self.estimate.scale

    def _switch(self) -> None:
        """The estimate, the remainder planned for it and its law, caught up to now."""
        est = estimate_scale(
            self.plan.modal, self.dt, self._yc, self._yt, self._u[: len(self._yc) - 1], self.grid
        )
        self.estimate = est
        try:
            branch = branch_plan(self.plan, est.scale, self.n_identify)
            cfg = scaled_config(self.cfg, est.scale)
            design = build_design(cfg)
        except (DesignError, PlanError) as exc:  # the plan as made, with the design as given
            self.fallback = str(exc)
            branch, cfg, design = self.plan, self.cfg, build_design(self.cfg)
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
        if k > 0:
            self._u.append(acted)
        self._yc.append(float(theta_c))
        self._yt.append(float(theta_t))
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
