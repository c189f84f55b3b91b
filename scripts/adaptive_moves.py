#!/usr/bin/env python3
"""Planned moves on arms whose frequencies are off the design model: FO-SMC on the plan as
shipped (``fo_smc_planned``) against the re-planned move of :class:`~flexlink_control.core.
adaptive.AdaptiveMove` (the scale estimated from the plan's first 0.2 s run open loop, the rest
planned for it), on the paper's arm (Table 1) and the physical link.

    python scripts/adaptive_moves.py [--scales 0.85,0.9,...] [--out docs/adaptive_moves.json]

Each row is an offline closed loop of 4 s with the arm's frequencies scaled (the physical link:
its EI), the plan made for the nominal arm from the plant's start (the paper's X(0)); settling:
the tip within 1 mrad of the target and staying. Extra rows: a 0.01 N m disturbance, 1 mrad
sensor noise, the command one period late, the modes' damping 0.02 (the design's 0.05), and the
0.05 kg payload the design does not know (the physical link). Prints a markdown table
(docs/design.md) and writes the numbers as JSON.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

ARMS = {
    "table1": ("config/fo_smc_planned.yaml", "config/plant_sim.yaml"),
    "physical": ("config/physical/fo_smc_planned.yaml", "config/physical/plant_sim.yaml"),
}
SCALES = (0.85, 0.88, 0.9, 0.93, 0.97, 1.0, 1.03, 1.07, 1.1, 1.12, 1.15)
EXTRAS = {
    "disturbance 0.01 N m": {"disturbance": 0.01},
    "noise 1 mrad": {"noise_std": [1e-3, 1e-3]},
    "delay 1 period": {"delay": 1.0},
    "damping 0.02": {"model.zeta": 0.02},
}
DURATION = 4.0


def _params(arm):
    from flexlink_control.core.params import load_params_file

    c, p = ARMS[arm]
    return load_params_file(ROOT / c, "fo_smc"), load_params_file(ROOT / p, "plant_sim")


def _run(job):
    from flexlink_control.core.adaptive import AdaptiveMove
    from flexlink_control.sim.loader import Setup
    from flexlink_control.sim.simulate import run_closed_loop, settling_time
    from flexlink_control.tools.compare.run import plan_params
    from flexlink_control.tools.compare.scenarios import _omega_scaled, _payload

    arm, law, scale, extra = job
    c, p = _params(arm)
    c, plan = plan_params(c, p)
    p2 = dict(p)
    if scale == "payload":
        p2.update(_payload(p2, 0.05))
    else:
        p2.update(_omega_scaled(p2, scale))
    p2.update(EXTRAS.get(extra, {}))
    setup = Setup.from_params(dict(c), p2, scenario="planned")
    t0 = time.perf_counter()
    if law == "adaptive":
        ctl = AdaptiveMove(setup.config, plan)
    else:
        ctl = setup.controller
    setup.plant.reset()
    tr = run_closed_loop(ctl, setup.plant, setup.reference, DURATION)
    ts = settling_time(tr.t, tr.tip_true - plan.target, 1e-3)
    out = {
        "arm": arm,
        "law": law,
        "scale": scale,
        "extra": extra,
        "settling_s": None if not np.isfinite(ts) else round(float(ts), 3),
        "peak_torque": round(float(np.max(np.abs(tr.u))), 4),
        "wall_s": round(time.perf_counter() - t0, 2),
    }
    if law == "adaptive":
        out["estimate"] = round(ctl.scale, 4)
        out["at_edge"] = ctl.estimate.at_edge
        out["remainder_s"] = round(ctl.branch.horizon, 3)
        out["fallback"] = ctl.fallback
        out["observer_exponent"] = ctl.observer_exponent
        out["replanned_for"] = ctl.arm
        out["payload_kg"] = ctl.payload
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scales", default=",".join(str(s) for s in SCALES))
    ap.add_argument("--out", default=str(ROOT / "docs/adaptive_moves.json"))
    ap.add_argument("--workers", type=int, default=None)
    a = ap.parse_args(argv)
    try:
        scales = [float(v) for v in a.scales.split(",")]
    except ValueError:
        print(f"adaptive_moves: --scales takes numbers separated by commas; got {a.scales!r}")
        return 2
    if not scales or any(not s > 0 for s in scales):
        print(f"adaptive_moves: every scale must be positive; got {a.scales!r}")
        return 2
    jobs = [(arm, law, s, "") for arm in ARMS for s in scales for law in ("shipped", "adaptive")]
    jobs += [
        (arm, law, s, e)
        for arm in ARMS
        for e in EXTRAS
        for s in (0.9, 1.0, 1.1)
        for law in ("shipped", "adaptive")
    ]
    jobs += [("physical", law, "payload", "") for law in ("shipped", "adaptive")]
    rows = []
    t0 = time.perf_counter()
    with ProcessPoolExecutor(a.workers) as ex:
        for i, r in enumerate(ex.map(_run, jobs), 1):
            rows.append(r)
            print(f"\r{i}/{len(jobs)} runs", end="", file=sys.stderr, flush=True)
    print(file=sys.stderr)
    doc = {"rows": rows, "duration_s": DURATION, "wall_s": round(time.perf_counter() - t0, 1)}
    Path(a.out).write_text(json.dumps(doc, indent=1) + "\n")
    print(table(rows))
    return 0


def table(rows) -> str:
    """The markdown table: per arm, scale and extra, the shipped and the adaptive times."""
    key = {}
    for r in rows:
        key.setdefault((r["arm"], r["extra"], r["scale"]), {})[r["law"]] = r
    lines = [
        "| arm | truth | also | fo_smc_planned [s] | re-planned [s] | re-planned for |",
        "|---|---|---|---|---|---|",
    ]

    def fmt(v):
        return "never" if v is None else f"{v:.3f}"

    for (arm, extra, scale), d in key.items():
        sh, ad = d.get("shipped", {}), d.get("adaptive", {})
        sc = "payload 0.05 kg" if scale == "payload" else f"x {scale:g}"
        lines.append(
            f"| {arm} | {sc} | {extra or '-'} | {fmt(sh.get('settling_s'))} | "
            f"{fmt(ad.get('settling_s'))} | {ad.get('replanned_for', '')}"
            + (" (its design failed a check: the plan as made)" if ad.get("fallback") else "")
            + " |"
        )
    return "\n".join(lines)


if __name__ == "__main__":
    raise SystemExit(main())
