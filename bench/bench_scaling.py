#!/usr/bin/env python3
"""Cost per step against the number of simulated modes (2..20) and the observer order.

Plant: modes computed from the paper's physical parameters (model.source physics).
Controller: order v = 2 n_design observers (n_design = 1..5 design modes, v = n_x - 2),
surfaces placed by poles, random stable N and L (the cost does not depend on them).
"""

from __future__ import annotations

import math

import numpy as np

from flexlink_control.core.design import (
    functional_matrix,
    observer_from_free,
    rest_state_map,
    surface_from_poles,
)
from flexlink_control.core.laws.controller import FOSMC
from flexlink_control.core.model import PhysicalParams, compute_modes, paper, state_space
from flexlink_control.sim.plant import Plant

from common import ROOT, save, stats_us, timed


def main(n_calls=5000):
    phys = PhysicalParams(**paper.PHYSICAL)
    md = compute_modes(phys, 20)
    plant_rows = []
    for n in (2, 3, 5, 8, 10, 15, 20):
        p = Plant(md.truncated(n), 1e-3, [math.pi / 8])
        t = timed(lambda p=p: (p.measure(), p.step(0.1)), n_calls)
        plant_rows.append({"modes": n, "states": 2 * n + 2, **stats_us(t)})
    ctrl_rows = []
    rng = np.random.default_rng(0)
    for nd in (1, 2, 3, 4, 5):
        dm = state_space(md, nd)
        nx = dm.nstates
        poles = -np.linspace(10.0, 60.0, nx - 1)
        S = surface_from_poles(dm.A, dm.B, poles, 50.0, 0.001)
        F = functional_matrix(dm.A, dm.B, S)
        Ad, Bd = dm.discretize(1e-3)
        v = nx - 2
        N = np.diag(np.exp(-np.linspace(20.0, 80.0, v) * 1e-3))
        o = observer_from_free(Ad, Bd, dm.C, F, N, rng.standard_normal((v, 2)), 1e-3)
        c = FOSMC(o, S, S.GB(dm.B), nd + 1, x0_map=o.T @ rest_state_map(dm.C))
        t = timed(lambda c=c: c.step(0.4, 0.41, math.pi / 4), n_calls)
        ctrl_rows.append({"design_modes": nd, "observer_order": v, **stats_us(t)})
    save("scaling", {"plant_step": plant_rows, "controller_step": ctrl_rows})
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(1, 2, figsize=(9, 3.5))
    panels = (
        (plant_rows, "modes", "simulated modes", "us per plant step (measure + step)"),
        (ctrl_rows, "observer_order", "observer order v", "us per FO-SMC step"),
    )
    for a, (rows, key, xlabel, ylabel) in zip(ax, panels, strict=True):
        x = [r[key] for r in rows]
        a.plot(x, [r["median_us"] for r in rows], "o-", label="median")
        a.plot(x, [r["p99_us"] for r in rows], "s--", label="p99")
        a.set_xlabel(xlabel)
        a.set_ylabel(ylabel)
        a.grid(alpha=0.3)
        a.legend()
    fig.tight_layout()
    out = ROOT / "docs" / "figures"
    out.mkdir(parents=True, exist_ok=True)
    fig.savefig(out / "scaling.png", dpi=110)
    for r in plant_rows:
        print(
            f"plant {r['modes']:2d} modes: {r['median_us']:.2f} us median, {r['p99_us']:.2f} us "
            "p99"
        )
    for r in ctrl_rows:
        print(
            f"controller order {r['observer_order']:2d}: {r['median_us']:.2f} us median, "
            f"{r['p99_us']:.2f} us p99"
        )


if __name__ == "__main__":
    main()
