#!/usr/bin/env python3
"""Robustness of the shipped design: frequency errors, measurement noise, quantisation,
disturbance.

Prints a markdown table (used in docs/design.md).  Each row is an offline
closed loop of the shipped configs with one change to the plant.
"""

from __future__ import annotations

import math
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from flexlink_control.design import closed_loop_matrix, spectral_radius  # noqa: E402
from flexlink_control.loader import Setup, plant_params  # noqa: E402
from flexlink_control.simulate import metrics  # noqa: E402


def row(label, plant_over, mode="regulation", duration=None):
    s = Setup.from_files(
        ROOT / "config/fo_smc.yaml",
        ROOT / "config/plant_sim.yaml",
        scenario=mode,
        plant_overrides=plant_over,
    )
    plant = s.plant
    A, B = plant.ss.discretize(plant.dt)
    rho = spectral_radius(closed_loop_matrix(s.design.observer, A, B, plant.ss.C))
    dur = duration or (5.0 if mode == "regulation" else 7.0)
    tr = s.run(dur)
    m = metrics(tr)
    late = tr.t >= dur - 2.0
    err = tr.tip_true[late] - tr.theta_d[late]
    rms = np.sqrt(np.mean(err**2)) * 1e3
    return (
        f"| {label} | {mode} | {rho:.5f} | {m['settling_time_1mrad']:.3f} | {rms:.4f} | "
        f"{np.std(tr.u[late]):.2e} | {m['max_overshoot'] * 1e3:.1f} |"
    )


def main() -> None:
    om = plant_params(ROOT / "config/plant_sim.yaml")["model.omega"]
    print(
        "| plant change | scenario | spectral radius (linear) | settles < 1 mrad at [s] | RMS tip "
        "error, last 2 s [mrad] | torque std, last 2 s [N m] | overshoot [mrad] |"
    )
    print("|---|---|---|---|---|---|---|")
    for mode in ("regulation", "tracking"):
        print(row("none (nominal)", {}, mode))
        for s in (0.9, 0.95, 1.05, 1.1):
            print(
                row(f"all omega x {s}", {"model.omega": [w * s for w in om]}, mode, duration=10.0)
            )
    for sd in (1e-5, 1e-4):
        print(row(f"noise std {sd:g} rad", {"noise_std": [sd, sd]}))
    print(row("encoder quantisation 2*pi/2^16 rad", {"quantization": [2 * math.pi / 2**16] * 2}))
    print(row("disturbance torque 0.01 N m", {"disturbance": 0.01}))
    print(row("zeta 0.02 instead of 0.05", {"model.zeta": 0.02}, duration=10.0))


if __name__ == "__main__":
    main()
