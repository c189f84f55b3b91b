#!/usr/bin/env python3
"""Robustness of a design (the shipped one by default): frequency errors, measurement noise,
quantisation, disturbance, hub friction, input delay.

    python scripts/robustness.py [--config config/fo_smc_paper.yaml]

Prints a markdown table (used in docs/design.md).  Each row is an offline closed loop of the
config with the shipped plant and one change to it; the last column is issue 10's target where it
sets one.
"""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from flexlink_control.core.design import closed_loop_matrix, spectral_radius  # noqa: E402
from flexlink_control.sim.loader import Setup, plant_params  # noqa: E402
from flexlink_control.sim.simulate import metrics  # noqa: E402

CONFIG = ROOT / "config/fo_smc.yaml"


def row(label, plant_over, mode="regulation", duration=None, target=""):
    s = Setup.from_files(
        CONFIG,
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
    peak = np.max(np.abs(err)) * 1e3
    return (
        f"| {label} | {mode} | {rho:.5f} | {m['settling_time_1mrad']:.3f} | {rms:.4f} | "
        f"{peak:.4f} | {np.std(tr.u[late]):.2e} | {m['max_overshoot_rad'] * 1e3:.1f} | {target} |"
    )


def main() -> None:
    global CONFIG
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--config", default=str(CONFIG), help="fo_smc parameters file")
    CONFIG = Path(ap.parse_args().config)
    om = plant_params(ROOT / "config/plant_sim.yaml")["model.omega"]
    print(
        "| plant change | scenario | spectral radius (linear) | settles < 1 mrad at [s] | RMS tip "
        "error, last 2 s [mrad] | peak tip error, last 2 s [mrad] | torque std, last 2 s [N m] "
        "| overshoot [mrad] | target (issue 10) |"
    )
    print("|---|---|---|---|---|---|---|---|---|")
    for mode in ("regulation", "tracking"):
        print(
            row(
                "none (nominal)",
                {},
                mode,
                target="<= 1.3 s" if mode == "regulation" else "<= 1.5 s",
            )
        )
        for s in (0.9, 0.95, 1.05, 1.1):
            print(
                row(f"all omega x {s}", {"model.omega": [w * s for w in om]}, mode, duration=10.0)
            )
    noise = {1e-5: "", 1e-4: "torque std <= 0.01", 1e-3: "torque std <= 0.05"}
    for sd, target in noise.items():
        print(
            row(f"noise std {sd:g} rad, seed 1", {"noise_std": [sd, sd], "seed": 1}, target=target)
        )
    print(row("encoder 2*pi/2^16 rad", {"quantization": [2 * math.pi / 2**16] * 2}))
    print(row("encoder 2*pi/4096 rad", {"quantization": [2 * math.pi / 4096] * 2}))
    print(row("disturbance torque 0.01 N m", {"disturbance": 0.01}))
    print(
        row(
            "disturbance torque 0.05 N m",
            {"disturbance": 0.05},
            duration=6.0,
            target="< 0.05 mrad, <= 1.5 s",
        )
    )
    print(
        row(
            "disturbance 0.05 sin(2 pi 0.5 t) N m",
            {"disturbance_amplitude": 0.05, "disturbance_frequency": 0.5},
            duration=8.0,
        )
    )
    print(
        row(
            "hub friction: Coulomb 0.02 N m, viscous 0.002 N m s/rad",
            {"friction.coulomb": 0.02, "friction.viscous": 0.002},
            duration=8.0,
            target="< 0.1 mrad, torque std < 0.005",
        )
    )
    print(row("input delay 1 sample", {"delay": 1.0}))
    print(row("zeta 0.02 instead of 0.05", {"model.zeta": 0.02}, duration=10.0))


if __name__ == "__main__":
    main()
