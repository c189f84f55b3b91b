"""A control law by name, for the arm of a verified design: FO-SMC, the baselines, the planned
laws. The one builder the comparison (``flexlink compare``) and the baseline node share.
"""

from __future__ import annotations

import dataclasses
from typing import Mapping

import numpy as np

from flexlink_control.core.errors import ConfigError
from flexlink_control.core.laws.baselines import (
    DEFAULT_BASELINES,
    LAWS,
    LQG,
    PD,
    PLANNED_LAWS,
    FullStateSMC,
    PlannedPD,
    zv,
    zvd,
)

__all__ = ["build_law"]


def _pd_shaper_mode(design, kp: float, kd: float, kt: float) -> tuple[float, float]:
    """The lowest lightly damped mode of the PD loop on the design model (continuous)."""
    dm = design.design_model
    n = dm.nstates
    nq = n // 2
    K = np.zeros(n)
    K += kp * dm.C[0] + kt * dm.C[1]
    K[nq:] += kd * dm.C[0, :nq]
    A = dm.A - np.outer(dm.B[:, 0], K)
    ev = np.linalg.eigvals(A)
    ev = ev[np.imag(ev) > 1e-6]
    w = np.abs(ev)
    z = -np.real(ev) / w
    cand = np.flatnonzero(z < 0.5)
    i = cand[np.argmin(w[cand])] if cand.size else int(np.argmin(w))
    return float(w[i]), float(max(z[i], 0.0))


def build_law(
    name: str,
    design,
    cfg,
    params: Mapping | None = None,
    *,
    plant=None,
    controller=None,
):
    """The law ``name`` for the arm of a verified ``design`` (its design model, rate) with the
    controller config ``cfg`` (torque limit) and the baseline parameters ``params`` (defaults:
    :data:`DEFAULT_BASELINES`). ``fo_smc`` is ``controller`` (or built); ``smc_full_state``
    needs the simulated ``plant``.

    Parameters
    ----------
    name : str
        The law (:data:`LAWS`).
    design : Design
        The verified design.
    cfg : ControllerConfig
        The controller config.
    params : mapping, optional
        The baselines' parameters.
    plant : Plant, optional
        The simulated plant (smc_full_state reads its state).
    controller : FOSMC, optional
        The FO-SMC law, when already built.
    """
    from flexlink_control.core.assembly import build_controller

    if name not in LAWS:
        raise ValueError(f"unknown law {name!r}; one of {', '.join(LAWS)}")
    dt, um = cfg.dt, cfg.control.u_max
    if name == "fo_smc":
        return controller if controller is not None else build_controller(design, cfg)
    if name == "smc_full_state":
        if plant is None:
            raise ValueError(
                "smc_full_state reads the plant's true state: it runs in simulation only"
            )
        return FullStateSMC(
            build_controller(design, cfg), design.F, design.design_model.nmodes, plant
        )
    if name in PLANNED_LAWS:
        return _planned_law(name, design, cfg, params)
    p = dict(DEFAULT_BASELINES.get(name, {}))
    p.update(params or {})
    if name.startswith("pd"):
        shaper = None
        if name != "pd":
            w, z = _pd_shaper_mode(design, p["kp"], p["kd"], p["kt"])
            make = zv if name == "pd_zv" else zvd
            shaper = make(w * p.get("shaper_scale", 1.0), z, dt)
        return PD(p["kp"], p["kd"], dt, u_max=um, kt=p["kt"], shaper=shaper)
    inv_J = design.design_model.B[design.nq, 0]  # 1/J sits in B's rigid row
    return LQG.design(
        design.design_model,
        dt,
        q_tip=p["q_tip"],
        q_rate=p["q_rate"],
        q_modes=p["q_modes"],
        r=p.get("r", 1.0),
        w=p["w"],
        v=p["v"],
        J=1.0 / inv_J,
        u_max=um,
        integral=bool(p.get("integral", False)),
        q_int=p.get("q_int", 0.0),
    )


def _planned_law(name: str, design, cfg, params: Mapping | None):
    """A law that runs the plan of ``reference.plan_file``: FO-SMC with it as the reference
    (``fo_smc_planned``), its rest re-planned for the arm's frequency scale
    (``fo_smc_replanned``), its torque open loop (``plan_ol``), or with PD (``plan_pd``).
    """
    from flexlink_control.core.assembly import build_controller
    from flexlink_control.core.planning import load_plan

    if not cfg.reference.plan_file:
        raise ConfigError(f"{name} runs a plan: set reference.plan_file ('flexlink plan')")
    if name == "fo_smc_planned":
        planned = dataclasses.replace(
            cfg, reference=dataclasses.replace(cfg.reference, mode="planned")
        )
        return build_controller(design, planned)
    plan = load_plan(cfg.reference.plan_file)
    if name == "fo_smc_replanned":
        from flexlink_control.core.assembly.adaptive import AdaptiveMove

        return AdaptiveMove(cfg, plan)
    if abs(plan.dt - cfg.dt) > 1e-12:
        raise ConfigError(f"the plan is at {1 / plan.dt:g} Hz, the law at {cfg.rate_hz:g} Hz")
    p = {"kp": 0.0, "kd": 0.0, "kt": 0.0}
    if name == "plan_pd":
        p = dict(DEFAULT_BASELINES["plan_pd"])
        p.update(params or {})
    return PlannedPD(
        plan.u,
        plan.hub(),
        plan.hub_rate(),
        plan.tip(),
        p["kp"],
        p["kd"],
        p["kt"],
        cfg.dt,
        u_max=cfg.control.u_max,
    )
