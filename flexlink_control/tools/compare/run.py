"""One law on one scenario, and the comparison of every law: the same closed loop as ``flexlink
simulate``, the planned laws on the same plan, the arms checked to be the same.
"""

from __future__ import annotations

import time
from pathlib import Path
from typing import Callable, Mapping

import numpy as np

from flexlink_control.core.assembly.registry import build_law
from flexlink_control.core.errors import ConfigError
from flexlink_control.core.laws.baselines import (
    LAWS,
    PLANNED_FO_SMC,
    PLANNED_LAWS,
    time_optimal_bound,
)
from flexlink_control.sim.loader import Setup
from flexlink_control.sim.parallel import WorkPool
from flexlink_control.sim.simulate import metrics, run_closed_loop
from flexlink_control.tools.compare.scenarios import DURATIONS, SCENARIOS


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
    from flexlink_control.core.parameters.config import ControllerConfig, PlantConfig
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
    if name in PLANNED_FO_SMC:
        setup = _setup(controller, plant, scenario, mode="planned")[0]
    law = _law(name, setup, params)
    setup.plant.reset()
    tr = run_closed_loop(law, setup.plant, setup.reference, duration)
    if name in PLANNED_FO_SMC:  # against the target (the regulation's theta_d), not the plan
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
        fo_smc's parameters for ``fo_smc_planned`` and ``fo_smc_replanned`` (a design tuned for
        the planned reference, ``config/fo_smc_planned.yaml``): the same arm as ``controller``
        (default: it).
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
            planned if name in PLANNED_FO_SMC else dict(controller),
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
    from flexlink_control.core.parameters.schema import FO_SMC_PARAMS
    from flexlink_control.core.params import merge_defaults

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
