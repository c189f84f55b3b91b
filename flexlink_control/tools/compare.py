"""FO-SMC against the baselines on the same arm: scenarios, fair tuning, the comparison.

Every law (:data:`~flexlink_control.core.baselines.LAWS`) is built from the same controller
parameters file (model, rate, torque limit, reference) plus its own parameters
(``config/baselines.yaml``), and runs in the same closed loop as ``flexlink simulate``
(:func:`~flexlink_control.sim.simulate.run_closed_loop`) on the same plant; the fo_smc row is
exactly
``flexlink simulate``'s run.

**Fair tuning** (:func:`tune_baseline`): each baseline's free parameters minimise the same
objective — the largest time to stay within 1 mrad of the target on the regulation of the 5-mode
truth at nominal frequencies and at +-10 % (``J_TUNE_SCALES``), torque within u_max (the law
saturates), a failure to settle counting as the run's length plus the final error — by
Nelder-Mead (``scipy.optimize.minimize``) from a documented start, within the same wall-time
budget as ``flexlink tune`` (170 s). The result, the command, the seed and the cost are stored
in ``config/baselines.yaml`` (``scripts/tune_baselines.py``).
"""

from __future__ import annotations

import math
import time
from pathlib import Path
from typing import Callable, Mapping

import numpy as np

from flexlink_control.core.baselines import (
    DEFAULT_BASELINES,
    LAWS,
    PLANNED_LAWS,
    TUNED_PARAMS,
    time_optimal_bound,
)
from flexlink_control.core.errors import ConfigError
from flexlink_control.core.laws import build_law
from flexlink_control.sim.loader import Setup
from flexlink_control.sim.parallel import WorkPool
from flexlink_control.sim.simulate import metrics, run_closed_loop

__all__ = [
    "SCENARIOS",
    "DEFAULT_BASELINES",
    "build_law",
    "run_law",
    "compare",
    "tune_baseline",
    "TUNED_PARAMS",
    "same_arm",
]

#: Run lengths [s] of the comparison (longer than ``flexlink simulate``'s defaults, so that a slow
#: law's settling time is measured; ``flexlink simulate --duration 8`` gives the fo_smc row).
DURATIONS = {"regulation": 8.0, "tracking": 10.0}

#: The scenarios of ``flexlink compare``: (reference mode, plant overrides as a function of the
#: flat plant and controller parameters).
SCENARIOS: dict[str, tuple[str, Callable[[dict, dict], dict]]] = {
    "regulation": ("regulation", lambda p, c: {}),
    "tracking": ("tracking", lambda p, c: {}),
    "omega_0.9": ("regulation", lambda p, c: _omega_scaled(p, 0.9)),
    "omega_1.1": ("regulation", lambda p, c: _omega_scaled(p, 1.1)),
    "zeta_0.02": ("regulation", lambda p, c: {"model.zeta": 0.02}),
    "payload": ("regulation", lambda p, c: _payload(p, 0.05)),
    "noise_1e-4": ("regulation", lambda p, c: {"noise_std": [1e-4, 1e-4]}),
    "noise_1e-3": ("regulation", lambda p, c: {"noise_std": [1e-3, 1e-3]}),
    "disturbance_0.01": ("regulation", lambda p, c: {"disturbance": 0.01}),
    "delay_1": ("regulation", lambda p, c: {"delay": 1.0}),
    "friction": (
        "regulation",
        lambda p, c: {"friction.coulomb": 0.02, "friction.viscous": 0.002},
    ),
    # issue 35: from rest near the target, where a loop with the hub nearly braked hunts
    "friction_rest": (
        "regulation",
        lambda p, c: {
            "friction.coulomb": 0.02,
            "friction.stiction": 0.03,
            "initial_state": [c.get("reference.target", math.pi / 4) - FRICTION_REST_BELOW],
        },
    ),
}

#: The friction_rest scenario's start: at rest this far below the target [rad] (the planned move
#: and the regulation of the physical link hunted from there, docs/design.md).
FRICTION_REST_BELOW = 0.02

#: Frequency scales of the truth the tuning objective takes the worst of.
J_TUNE_SCALES = (0.9, 1.0, 1.1)


def _omega_scaled(p: dict, s: float) -> dict:
    if p["model.source"] == "physics":
        return {"model.EI": p["model.EI"] * s * s}  # omega ~ sqrt(EI)
    return {"model.omega": [w * s for w in p["model.omega"]]}


def _payload(p: dict, m: float) -> dict:
    """A tip mass the design does not know. Table 1 gives no mode shapes for another payload,
    so this plant is the paper's link from its physics with the payload (docs/comparison.md).
    """
    return {"model.source": "physics", "model.m_p": m}


def _law(name: str, setup: Setup, params: Mapping | None = None):
    return build_law(
        name,
        setup.design,
        setup.config,
        params,
        plant=setup.plant,
        controller=setup.controller,
    )


def _setup(
    controller: Mapping, plant: Mapping, scenario: str, mode: str | None = None
) -> tuple[Setup, float]:
    smode, over = SCENARIOS[scenario]
    p = dict(plant)
    p.update(over(p, controller))
    setup = Setup.from_params(dict(controller), p, scenario=mode or smode)
    return setup, DURATIONS[smode]


def plan_of(controller: Mapping, plant: Mapping, *, margin: float | None = None):
    """The plan of the controller's planned reference: its own plan file when it names one,
    else the minimum-time move of its model (its truth modes) from the plant's initial angle to
    the reference's target, within u_max (1 - margin) and the controller's rate limit
    (:func:`~flexlink_control.core.planning.plan_for`; margin None: ``reference.plan_margin``).

    Parameters
    ----------
    controller : mapping
        fo_smc's parameters.
    plant : mapping
        plant_sim's parameters (the start).
    margin : float, optional
        The torque margin.
    """
    from flexlink_control.core.config import ControllerConfig, PlantConfig
    from flexlink_control.core.planning import load_plan, plan_for

    if controller.get("reference.plan_file"):
        return load_plan(controller["reference.plan_file"])
    cfg = ControllerConfig.coerce(dict(controller))
    start = PlantConfig.coerce(dict(plant)).start_angle
    return plan_for(cfg, start, cfg.reference.target, margin=margin)


def plan_params(controller: Mapping, plant: Mapping, *, margin: float | None = None):
    """(controller parameters with ``reference.plan_file``, the plan) for the controller's
    planned reference (:func:`plan_of`): a plan made here goes to this process's plan folder
    (one file per distinct plan, removed when the process exits).

    Parameters
    ----------
    controller : mapping
        fo_smc's parameters.
    plant : mapping
        plant_sim's parameters (the start).
    margin : float, optional
        The torque margin.
    """
    c = dict(controller)
    if c.get("reference.plan_file"):
        return c, plan_of(c, plant)
    plan = plan_of(c, plant, margin=margin)
    return _local_plan(c, plan.to_dict()), plan


def run_law(
    name: str,
    controller: Mapping,
    plant: Mapping,
    scenario: str,
    params: Mapping | None = None,
    *,
    trajectory: bool = False,
):
    """One law on one scenario: metrics of ``flexlink simulate`` plus the torque std. A law that
    runs a plan (:data:`PLANNED_LAWS`) runs on the regulation scenarios only (None on the
    others), and its metrics are against the target, as the regulation's are.

    Parameters
    ----------
    name : str
        The law.
    controller : mapping
        fo_smc's parameters.
    plant : mapping
        plant_sim's parameters.
    scenario : str
        The scenario (:data:`SCENARIOS`).
    params : mapping, optional
        The baselines' parameters.
    trajectory : bool
        Also return the run's trajectory.
    """
    mode = SCENARIOS[scenario][0]
    if name in PLANNED_LAWS and mode != "regulation":
        return (None, None) if trajectory else None
    setup, duration = _setup(controller, plant, scenario)
    if name == "fo_smc_planned":
        setup = _setup(controller, plant, scenario, mode="planned")[0]
    law = _law(name, setup, params)
    setup.plant.reset()
    tr = run_closed_loop(law, setup.plant, setup.reference, duration)
    if name == "fo_smc_planned":  # against the target (the regulation's theta_d), not the plan
        tr.theta_d[:] = setup.reference.target
    m = metrics(tr)
    m["torque_std"] = float(np.std(tr.u))
    return (m, tr) if trajectory else m


#: plan files written on this worker, by the plan's digest (a cluster's worker has no access to
#: the file the study wrote: the plan travels with the job)
_PLANS: dict[str, str] = {}


def _plan_dir() -> Path:
    """The folder of plan files of this process, made once, removed when the process exits."""
    if "" not in _PLANS:
        import atexit
        import shutil
        import tempfile
        from multiprocessing import util

        d = tempfile.mkdtemp(prefix="flexlink_plans_")
        atexit.register(shutil.rmtree, d, ignore_errors=True)
        # a pool's worker leaves by os._exit, after multiprocessing's finalizers (not atexit's)
        util.Finalize(
            None, shutil.rmtree, args=(d,), kwargs={"ignore_errors": True}, exitpriority=0
        )
        _PLANS[""] = d
    return Path(_PLANS[""])


def _local_plan(c: dict, plan_doc: dict | None) -> dict:
    """``c`` with ``reference.plan_file`` naming ``plan_doc`` in this process's plan folder."""
    if plan_doc is None:
        return c
    import hashlib
    import json

    text = json.dumps(plan_doc)
    key = hashlib.sha1(text.encode()).hexdigest()
    if key not in _PLANS:
        path = _plan_dir() / f"plan_{key[:16]}.json"
        path.write_text(text)
        _PLANS[key] = str(path)
    return dict(c, **{"reference.plan_file": _PLANS[key]})


def _job(args):
    name, c, p, scenario, params, plan_doc = args
    c = _local_plan(c, plan_doc)
    m, tr = run_law(name, c, p, scenario, params, trajectory=True)
    if tr is None:
        return name, scenario, None, None
    err = tr.tip_true - tr.theta_d
    return name, scenario, m, (tr.t[::4], err[::4], tr.u[::4])


def compare(
    controller: Mapping,
    plant: Mapping,
    laws=LAWS,
    scenarios=tuple(SCENARIOS),
    baselines: Mapping | None = None,
    *,
    workers: int | None = None,
    progress: Callable[[int, int], None] | None = None,
    cluster: str | None = None,
    planned_controller: Mapping | None = None,
) -> tuple[dict, dict]:
    """Every law on every scenario on all cores, or on a Dask ``cluster``
    (:class:`~flexlink_control.sim.parallel.WorkPool`); returns (comparison document, traces).

    Parameters
    ----------
    controller : mapping
        fo_smc's parameters.
    plant : mapping
        plant_sim's parameters.
    laws : sequence of str
        The laws compared.
    scenarios : sequence of str
        The scenarios.
    baselines : mapping, optional
        The baselines' parameters (default: the tuned ones).
    workers : int, optional
        The local pool's processes (default: the cores).
    progress : callable, optional
        Called with (done, total).
    cluster : str, optional
        A Dask cluster in place of the pool.
    planned_controller : mapping, optional
        fo_smc's parameters for ``fo_smc_planned`` (a design tuned for the planned reference,
        ``config/fo_smc_planned.yaml``): the same arm as ``controller`` (default: it).
    """
    for s in scenarios:
        if s not in SCENARIOS:
            raise ValueError(f"unknown scenario {s!r}; one of {', '.join(SCENARIOS)}")
    t0 = time.perf_counter()
    plan = None
    if any(name in PLANNED_LAWS for name in laws):
        controller, plan = plan_params(controller, plant)
    plan_doc = plan.to_dict() if plan is not None else None
    planned = dict(controller)
    if planned_controller is not None:
        same_arm(controller, planned_controller)
        planned = dict(planned_controller, **{"reference.plan_file": ""})
    jobs = [
        (
            name,
            planned if name == "fo_smc_planned" else dict(controller),
            dict(plant),
            s,
            (baselines or {}).get(name),
            plan_doc,
        )
        for name in laws
        for s in scenarios
    ]
    out: dict = {name: {} for name in laws}
    traces: dict = {s: {} for s in scenarios}
    with WorkPool(cluster, workers=workers) as pool:
        n, where = pool.workers, pool.where
        for name, s, m, tr in pool.map(_job, jobs, progress=progress):
            if m is None:  # a planned law on a scenario that is not a move
                continue
            out[name][s] = m
            traces[s][name] = tr
    setup, _ = _setup(controller, plant, "regulation")
    md = setup.design
    J = 1.0 / md.design_model.B[md.nq, 0]
    move = abs(setup.reference(0.0)[0] - setup.plant.x[0])
    doc = {
        "controllers": out,
        "time_optimal_bound": time_optimal_bound(J, setup.config.control.u_max, move),
        "time_optimal_bound_inputs": {
            "J": J,
            "u_max": setup.config.control.u_max,
            "move": move,
        },
        "flexible_time_optimal_bound": _flexible_bound(controller, plant, move),
        "plan_margin": plan.margin if plan is not None else None,
        "scenarios": list(scenarios),
        "command_unit": setup.config.model.actuator.unit,
        "wall_time_s": time.perf_counter() - t0,
        "workers": n,
        "ran_on": where,
    }
    return doc, traces


#: What two fo_smc parameter sets must share to be designs for one arm (a plan made for one
#: is then the other's too).
ARM_KEYS = ("rate_hz", "control.u_max", "verify.truth_modes")


def same_arm(controller: Mapping, other: Mapping) -> None:
    """Raise :class:`ConfigError` naming the first difference when ``other`` is not a design for
    the arm of ``controller`` (its ``model.*``, rate, torque limit, modes).

    Parameters
    ----------
    controller, other : mapping
        fo_smc's parameters (flat).
    """
    from flexlink_control.core.params import merge_defaults
    from flexlink_control.core.schema import FO_SMC_PARAMS

    a, b = (
        merge_defaults(FO_SMC_PARAMS, dict(controller)),
        merge_defaults(FO_SMC_PARAMS, dict(other)),
    )
    keys = sorted({k for k in (*a, *b) if k.startswith("model.")} | set(ARM_KEYS))
    for k in keys:
        if a.get(k) != b.get(k):
            raise ConfigError(
                f"the planned design is for another arm: {k} is {b.get(k)!r}, "
                f"the controller's {a.get(k)!r}"
            )


def _flexible_bound(controller: Mapping, plant: Mapping, move: float) -> dict:
    """The minimum-time rest-to-rest move of the controller's model (``flexlink plan`` at full
    torque) from the plant's initial angle to the target: what no law can beat on that model.
    """
    from flexlink_control.core.planning import PlanError

    try:
        p = plan_of(dict(controller, **{"reference.plan_file": ""}), plant, margin=0.0)
    except PlanError as exc:
        return {"seconds": None, "why": str(exc)}
    return {"seconds": p.horizon, "modes": p.modes, "move": move, "lp_solves": p.lp_solves}


# ----------------------------------------------------------------------------
# Fair tuning
# ----------------------------------------------------------------------------


#: Length of the tuning runs [s]: long enough to measure a slow law's settling time.
TUNE_HORIZON = 8.0


def objective(name: str, controller: Mapping, plant: Mapping, params: Mapping) -> float:
    """Worst settling time (1 mrad) of the regulation over the truths at ``J_TUNE_SCALES``
    frequency scales, in runs of ``TUNE_HORIZON`` s; a run unsettled at the end costs the
    horizon plus its largest error over the last second in mrad (so the search still sees which
    way is better).
    """
    worst = 0.0
    for s in J_TUNE_SCALES:
        p = dict(plant)
        p.update(_omega_scaled(p, s))
        setup = Setup.from_params(dict(controller), p, scenario="regulation")
        try:
            law = _law(name, setup, params)
        except (ValueError, np.linalg.LinAlgError):
            return 1e6
        setup.plant.reset()
        tr = run_closed_loop(law, setup.plant, setup.reference, TUNE_HORIZON)
        m = metrics(tr)
        if not m["finite"]:
            return 1e6
        ts = m["settling_time_1mrad"]
        if ts is not None and math.isfinite(ts):
            cost = ts
        else:
            late = tr.t >= TUNE_HORIZON - 1.0
            err = np.abs(tr.tip_true[late] - tr.theta_d[late])
            cost = TUNE_HORIZON + min(1e3 * float(np.max(err)), 1e3)
        worst = max(worst, cost)
    return worst


def tune_baseline(
    name: str,
    controller: Mapping,
    plant: Mapping,
    *,
    budget: float = 170.0,
    seed: int = 0,
    progress: Callable[[int, float], None] | None = None,
) -> dict:
    """Nelder-Mead on the log-parameters of ``name`` from :data:`TUNED_PARAMS`, restarted from
    perturbed points (seeded) while the budget lasts; returns the best parameters and cost.

    Parameters
    ----------
    name : str
        The baseline (:data:`TUNED_PARAMS`).
    controller : mapping
        fo_smc's parameters.
    plant : mapping
        plant_sim's parameters.
    budget : float
        Seconds of search.
    seed : int
        Seed of the restarts' perturbations.
    progress : callable, optional
        Called with (restart, best cost).
    """
    from scipy import optimize

    if name in PLANNED_LAWS:  # one plan for every evaluation
        controller = plan_params(controller, plant)[0]
    start = TUNED_PARAMS[name]
    keys = list(start)
    x0 = np.log([start[k] for k in keys])
    rng = np.random.default_rng(seed)
    t_end = time.perf_counter() + budget
    best = {"cost": objective(name, controller, plant, start), "params": dict(start)}
    evals = [1]

    def f(x):
        if time.perf_counter() > t_end:
            raise _Budget()
        params = dict(DEFAULT_BASELINES[name])
        params.update({k: float(math.exp(v)) for k, v in zip(keys, x, strict=True)})
        c = objective(name, controller, plant, params)
        evals[0] += 1
        if c < best["cost"]:
            best.update(cost=c, params=params)
            if progress:
                progress(evals[0], c)
        return c

    restart = 0
    while time.perf_counter() < t_end:
        xs = np.log([best["params"][k] for k in keys])
        if restart:
            xs = xs + rng.normal(0.0, 0.5, size=xs.size)
        try:
            optimize.minimize(f, xs, method="Nelder-Mead", options={"xatol": 1e-3, "fatol": 1e-3})
        except _Budget:
            break
        restart += 1
    return {
        "law": name,
        "params": {k: best["params"][k] for k in keys},
        "cost": best["cost"],
        "evaluations": evals[0],
        "restarts": restart,
        "budget_s": budget,
        "seed": seed,
        "start": dict(start),
        "start_cost": objective(name, controller, plant, start),
        "x0": [float(v) for v in x0],
    }


class _Budget(Exception):
    pass


# ----------------------------------------------------------------------------
# flexlink compare
# ----------------------------------------------------------------------------

#: The columns of comparison.md.
TABLE_KEYS = (
    "settling_time_1mrad",
    "peak_command",
    "final_tip_error_rad",
    "rms_tip_error_rad",
    "torque_std",
)


def load_baselines(path) -> dict:
    """``{law: {param: value}}`` from a baselines parameters file (``config/baselines.yaml``)."""
    from flexlink_control.core.params import load_params_file

    flat = load_params_file(path, "baseline")
    out: dict = {}
    for k, v in flat.items():
        if "." in k:
            law, name = k.split(".", 1)
            out.setdefault(law, {})[name] = v
    return out


def _fmt(key: str, v) -> str:
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return "never"
    if key == "settling_time_1mrad":
        return f"{v:.3f}"
    if key in ("final_tip_error_rad", "rms_tip_error_rad"):
        return f"{v * 1e3:.3g}"
    return f"{v:.3g}"


def table(doc: dict) -> str:
    """comparison.md's table: one block per scenario, one row per law (the command in its unit:
    N m, or V for a motor arm).
    """
    unit = doc.get("command_unit", "N m")
    what = "torque" if unit == "N m" else "command"
    lines = [
        f"| scenario | law | settles within 1 mrad [s] | peak {what} [{unit}] | final tip error "
        f"[mrad] | rms tip error [mrad] | {what} std [{unit}] |",
        "|---|---|---|---|---|---|---|",
    ]
    laws = list(doc["controllers"])
    for s in doc["scenarios"]:
        for law in laws:
            m = doc["controllers"][law].get(s)
            if m is None:  # a planned law on a scenario that is not a move
                continue
            lines.append(
                f"| {s} | {law} | " + " | ".join(_fmt(k, m.get(k)) for k in TABLE_KEYS) + " |"
            )
    return "\n".join(lines)


def figures(traces: dict, out, u_max: float) -> list:
    """One figure per scenario: the tip error and the torque of every law."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    paths = []
    for s, by_law in traces.items():
        fig, (a1, a2) = plt.subplots(2, 1, figsize=(8, 6), sharex=True)
        for law, (t, e, u) in by_law.items():
            a1.plot(t, e * 1e3, label=law, lw=1)
            a2.plot(t, u, label=law, lw=0.8)
        a1.axhspan(-1, 1, color="0.85", lw=0)
        a1.set_ylim(-30, 30)
        a1.set_ylabel("tip error [mrad]")
        a2.axhline(u_max, color="k", ls=":", lw=0.8)
        a2.axhline(-u_max, color="k", ls=":", lw=0.8)
        a2.set_ylabel("torque [N m]")
        a2.set_xlabel("time [s]")
        a1.legend(ncol=3, fontsize=8)
        a1.set_title(f"{s}: tip error (band +-1 mrad, clipped at +-30) and torque")
        fig.tight_layout()
        p = out / f"{s}.png"
        fig.savefig(p, dpi=90)
        plt.close(fig)
        paths.append(p)
    return paths
