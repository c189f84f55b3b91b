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


def _overrides(p: dict, scale, extra: str) -> dict:
    """The plant's overrides of a named row: the scale (or the payload) and the extra."""
    from flexlink_control.tools.compare.scenarios import _omega_scaled, _payload

    over = _payload(p, 0.05) if scale == "payload" else _omega_scaled(p, scale)
    over.update(EXTRAS.get(extra, {}))
    return over


def _run(job):
    arm, law, scale, extra = job
    _, p = _params(arm)
    out = _run_arm(arm, law, _overrides(p, scale, extra))
    out.update(scale=scale, extra=extra)
    return out


def own_plan_s(arm: str, over: dict) -> float:
    """The minimum-time plan's duration [s] for the arm of the plant with ``over``, made knowing
    it (``flexlink plan`` on its true model: the plant's model parameters in the controller's
    config, the shipped margin), from the plant's start.
    """
    from flexlink_control.tools.compare.run import plan_of

    c, p = _params(arm)
    p2 = dict(p, **over)
    true = {k: v for k, v in p2.items() if k.startswith("model.") and k != "model.modes"}
    return plan_of(dict(c, **true, **{"reference.plan_file": ""}), p2).horizon


def _run_arm(arm: str, law: str, over: dict, handover: float | None = None) -> dict:
    """One move of ``law`` (shipped: fo_smc_planned; adaptive) on the arm's plant with ``over``,
    the plan made for the design model from that plant's start. ``handover`` None: the law's
    fit at once in its own step (the offline ideal); a time: as fo_smc runs it
    (``reference.replan`` with that handover, the loop against a driver reporting the torque).
    """
    from flexlink_control.core.assembly.adaptive import AdaptiveMove
    from flexlink_control.sim.loader import Setup
    from flexlink_control.sim.simulate import run_closed_loop, settling_time
    from flexlink_control.tools.compare.run import plan_params

    c, p = _params(arm)
    p2 = dict(p, **over)
    c, plan = plan_params(c, p2)
    setup = Setup.from_params(dict(c), p2, scenario="planned")
    t0 = time.perf_counter()
    if law == "adaptive" and handover is not None:
        setup = Setup.from_params(
            dict(c, **{"reference.replan": True, "reference.replan_handover": handover}),
            p2,
            scenario="planned",
        )
        ctl = setup.controller
        tr = setup.run(DURATION)
    else:
        ctl = AdaptiveMove(setup.config, plan) if law == "adaptive" else setup.controller
        setup.plant.reset()
        tr = run_closed_loop(ctl, setup.plant, setup.reference, DURATION)
    ts = settling_time(tr.t, tr.tip_true - plan.target, 1e-3)
    out = {
        "arm": arm,
        "law": law,
        "settling_s": None if not np.isfinite(ts) else round(float(ts), 3),
        "plan_s": round(plan.horizon, 3),
        "peak_torque": round(float(np.max(np.abs(tr.u))), 4),
        "wall_s": round(time.perf_counter() - t0, 2),
    }
    if law == "adaptive":
        out["handover_s"] = handover
        out["estimate"] = None if ctl.scale is None else round(ctl.scale, 4)
        out["at_edge"] = None if ctl.estimate is None else ctl.estimate.at_edge
        out["remainder_s"] = None if ctl.branch is None else round(ctl.branch.horizon, 3)
        out["fallback"] = ctl.fallback
        out["observer_exponent"] = ctl.observer_exponent
        out["replanned_for"] = ctl.arm
        out["payload_kg"] = ctl.payload
    return out


def _draw(n: int, seed: int) -> list[tuple[str, dict, dict]]:
    """``n`` arms of the physical link (the one with a payload model): frequencies x 0.88..1.12,
    damping 0.02..0.08, a tip mass 0..0.05 kg in half of them, 1e-4 rad sensor noise, from rest
    0.2..0.8 rad below the target; (label, what was drawn, plant overrides)."""
    import math

    from flexlink_control.tools.compare.scenarios import _omega_scaled, _payload

    _, p = _params("physical")
    rng = np.random.default_rng(seed)
    out = []
    for i in range(n):
        drawn = {
            "scale": round(float(rng.uniform(0.88, 1.12)), 4),
            "zeta": round(float(rng.uniform(0.02, 0.08)), 4),
            "payload_kg": round(float(rng.uniform(0.0, 0.05)), 4) if rng.random() < 0.5 else 0.0,
            "below_rad": round(float(rng.uniform(0.2, 0.8)), 4),
        }
        over = _omega_scaled(p, drawn["scale"])
        if drawn["payload_kg"]:
            over.update(_payload(dict(p, **over), drawn["payload_kg"]))
        over.update(
            {
                "model.zeta": drawn["zeta"],
                "noise_std": [1e-4, 1e-4],
                "initial_state": [math.pi / 4 - drawn["below_rad"]],
            }
        )
        out.append((f"mc{i}", drawn, over))
    return out


def _run_mc(job):
    label, drawn, law, over, handover = job
    if law == "own":
        return {"sample": label, "law": law, "own_plan_s": round(own_plan_s("physical", over), 3)}
    out = _run_arm("physical", law, over, handover)
    out.update(sample=label, drawn=drawn)
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scales", default=",".join(str(s) for s in SCALES))
    ap.add_argument("--out", default=str(ROOT / "docs/adaptive_moves.json"))
    ap.add_argument("--workers", type=int, default=None)
    ap.add_argument(
        "--monte-carlo",
        type=int,
        default=0,
        metavar="N",
        help="instead: N drawn arms of the physical link (frequency, damping, payload, start)",
    )
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument(
        "--handover",
        type=float,
        default=0.3,
        help="with --monte-carlo: the re-planned move as fo_smc runs it, its fit switched in "
        "this long after the identification (reference.replan_handover; default 0.3 s, fo_smc's); "
        "a negative value: the offline ideal (the fit at once)",
    )
    a = ap.parse_args(argv)
    if a.monte_carlo < 0:
        print(f"adaptive_moves: --monte-carlo takes a count >= 0; got {a.monte_carlo}")
        return 2
    if a.monte_carlo:
        return _monte_carlo(a)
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


def _monte_carlo(a) -> int:
    h = None if a.handover < 0 else a.handover
    jobs = [
        (label, drawn, law, over, h)
        for label, drawn, over in _draw(a.monte_carlo, a.seed)
        for law in ("own", "shipped", "adaptive")
    ]
    rows = []
    t0 = time.perf_counter()
    with ProcessPoolExecutor(a.workers) as ex:
        for i, r in enumerate(ex.map(_run_mc, jobs), 1):
            rows.append(r)
            print(f"\r{i}/{len(jobs)} runs", end="", file=sys.stderr, flush=True)
    print(file=sys.stderr)
    out = (
        a.out
        if a.out != str(ROOT / "docs/adaptive_moves.json")
        else str(ROOT / "docs/adaptive_moves_mc.json")
    )
    own = {r["sample"]: r["own_plan_s"] for r in rows if r["law"] == "own"}
    rows = [r for r in rows if r["law"] != "own"]
    for r in rows:
        r["own_plan_s"] = own[r["sample"]]
        ts = r["settling_s"]
        r["of_own_plan"] = None if ts is None else round(ts / r["own_plan_s"], 3)
    made = {r["sample"]: r["settling_s"] for r in rows if r["law"] == "shipped"}
    summary = {}
    for law in ("shipped", "adaptive"):
        ts = [r["settling_s"] for r in rows if r["law"] == law]
        done = np.array([t for t in ts if t is not None])
        excess = np.array(
            [
                r["settling_s"] - r["plan_s"]
                for r in rows
                if r["law"] == law and r["settling_s"] is not None
            ]
        )
        summary[law] = {
            "samples": len(ts),
            "settled_in_4s": int(done.size),
            "p50_s": round(float(np.percentile(done, 50)), 3) if done.size else None,
            "p90_s": round(float(np.percentile(done, 90)), 3) if done.size else None,
            "max_s": round(float(done.max()), 3) if done.size else None,
            "tail_after_plan_p90_s": round(float(np.percentile(excess, 90)), 3)
            if excess.size
            else None,
        }
        ratio = np.array(
            [
                np.inf if r["of_own_plan"] is None else r["of_own_plan"]
                for r in rows
                if r["law"] == law
            ]
        )
        slower = [
            (r["settling_s"] or np.inf) / (made[r["sample"]] or np.inf)
            for r in rows
            if r["law"] == law and made[r["sample"]]
        ]
        summary[law].update(
            of_own_plan_p50=round(float(np.percentile(ratio, 50)), 3),
            of_own_plan_p90=round(float(np.percentile(ratio, 90)), 3),
            of_own_plan_max=round(float(ratio.max()), 3),
            within_1_3x=int(np.sum(ratio <= 1.3)),
            within_1_15x=int(np.sum(ratio <= 1.15)),
            most_of_as_made=round(float(max(slower)), 3) if slower else None,
        )
    doc = {
        "summary": summary,
        "seed": a.seed,
        "handover_s": h,
        "rows": rows,
        "duration_s": DURATION,
        "wall_s": round(time.perf_counter() - t0, 1),
    }
    Path(out).write_text(json.dumps(doc, indent=1) + "\n")
    for law, d in summary.items():
        print(law, json.dumps(d))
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
