#!/usr/bin/env python3
"""How long ``flexlink plan`` takes: the minimum-time move of the shipped arms' models.

    python bench/bench_plan.py [--repeats 3]

For the 2-mode design model, the 5-mode truth, the 5-mode truth robust to frequencies x 0.9 and
x 1.1, and (physical arm: a physics model) robust to tip masses 0.025 and 0.05 kg (margin 0.2,
the paper's move pi/8 -> pi/4, 1 kHz): the wall time of ``planning.plan_move`` (median of the
repeats), against a baseline run in the same script: one offline closed loop of the same move
(``Setup.run(1.0)``, the object loop the nodes run).
Targets (issue 23): 2-mode within 2 s, 5-mode within 10 s on this machine.
Results: bench/results/plan.json.
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

from flexlink_control.core.parameters.config import (
    ControllerConfig,  # noqa: E402
    payload_truths,  # noqa: E402
)
from flexlink_control.core.planning import plan_move  # noqa: E402
from flexlink_control.sim.loader import Setup, controller_params  # noqa: E402

from common import ROOT, save  # noqa: E402

ARMS = {"table1": "config/fo_smc.yaml", "physical": "config/physical/fo_smc.yaml"}
CASES = {
    "2-mode design model": (2, (), ()),
    "5-mode truth": (5, (), ()),
    "5-mode, robust x0.9 x1.1": (5, (0.9, 1.1), ()),
    "5-mode, robust to payloads 0.025 0.05 kg": (5, (), (0.025, 0.05)),
}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=3)
    a = ap.parse_args()
    if a.repeats < 1:
        print("bench_plan: --repeats must be at least 1", file=sys.stderr)
        return 2
    out = {"repeats": a.repeats, "arms": {}}
    for arm, f in ARMS.items():
        params = controller_params(ROOT / f)
        cfg = ControllerConfig.coerce(params)
        s = Setup.from_files(ROOT / f, ROOT / f.replace("fo_smc", "plant_sim"))
        base = []
        for _ in range(a.repeats):
            t0 = time.perf_counter()
            s.run(1.0)
            base.append(time.perf_counter() - t0)
        rows = {}
        for name, (modes, scales, masses) in CASES.items():
            if masses and params.get("model.source") != "physics":
                continue  # a table model has no modes for another payload
            md = cfg.model.modal(modes)
            truths = payload_truths(params, masses, modes) if masses else {}
            walls, p = [], None
            for _ in range(a.repeats):
                t0 = time.perf_counter()
                p = plan_move(
                    md,
                    cfg.dt,
                    math.pi / 8,
                    math.pi / 4,
                    cfg.control.u_max,
                    margin=0.2,
                    robust_scales=scales,
                    robust_truths=truths,
                )
                walls.append(time.perf_counter() - t0)
            w = float(np.median(walls))
            rows[name] = {
                "modes": modes,
                "robust_scales": list(scales),
                "robust_payloads_kg": list(masses),
                "wall_s": w,
                "horizon_s": p.horizon,
                "lp_solves": p.lp_solves,
                "vs_closed_loop_1s": w / float(np.median(base)),
            }
            print(
                f"{arm} {name}: {w:.2f} s ({p.lp_solves} LPs), move {p.horizon:.3f} s, "
                f"{rows[name]['vs_closed_loop_1s']:.1f}x a 1 s closed loop",
                flush=True,
            )
        out["arms"][arm] = {"closed_loop_1s_wall_s": float(np.median(base)), "cases": rows}
    save("plan", out)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
