"""Fair tuning of a baseline: the same objective and budget as ``flexlink tune``'s."""

from __future__ import annotations

import math
import time
from typing import Callable, Mapping

import numpy as np

from flexlink_control.core.laws.baselines import (
    DEFAULT_BASELINES,
    PLANNED_LAWS,
    TUNED_PARAMS,
)
from flexlink_control.sim.loader import Setup
from flexlink_control.sim.simulate import metrics, run_closed_loop
from flexlink_control.tools.compare.run import _law, plan_params
from flexlink_control.tools.compare.scenarios import J_TUNE_SCALES, _omega_scaled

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
