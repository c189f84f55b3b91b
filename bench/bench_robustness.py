#!/usr/bin/env python3
"""Monte Carlo speed: ``flexlink robustness`` with 1000 samples on each shipped arm.

Issue 11's target: 1000 samples of a 4 s regulation within 60 s on this machine (all cores).
Per arm (the shipped designs: Table 1, the physical preset, the practice arm, the payload arm
and the stiff arm), the wall time of ``run_robustness`` with 1000 samples on all cores and its
pass fraction; as the baseline in the same run, the first 40 drawn samples on one core through
the object loop the nodes run (``run_closed_loop``: plant.measure, controller.step, plant.step)
and through the loop the Monte Carlo runs (``run_closed_loop_fast``), so that the speed-up reads
as a ratio whatever the machine's load. Writes bench/results/robustness.json and
docs/robustness/speed.md.

    python bench/bench_robustness.py [--samples 1000]
"""

from __future__ import annotations

import argparse
import os
import time
from pathlib import Path

from flexlink_control.core.resources import config_path
from flexlink_control.sim import montecarlo as mc
from flexlink_control.sim.loader import build_plant, controller_params, plant_params
from flexlink_control.sim.simulate import run_closed_loop, run_closed_loop_fast

from common import save

ROOT = Path(__file__).resolve().parent.parent
DOC = ROOT / "docs" / "robustness" / "speed.md"
ARMS = {
    "Table 1 (config/)": ("fo_smc.yaml", "plant_sim.yaml"),
    "physical preset (config/physical/)": ("physical/fo_smc.yaml", "physical/plant_sim.yaml"),
    "practice arm (config/practice_arm/)": (
        "practice_arm/fo_smc.yaml",
        "practice_arm/plant_sim.yaml",
    ),
    "payload arm (config/payload_arm/)": ("payload_arm/fo_smc.yaml", "payload_arm/plant_sim.yaml"),
    "stiff arm (config/stiff_arm/)": ("stiff_arm/fo_smc.yaml", "stiff_arm/plant_sim.yaml"),
}
BASELINE_SAMPLES = 40
TARGET_S = 60.0


def _substeps_only(plant):
    """The plant as it was before issue 11's work: every period on its 20 sub-steps."""
    plant.paths = "substeps"
    return plant


def _loops(c: dict, p: dict, n: int) -> tuple[float, float, float]:
    """Seconds per sample on one core over the same drawn plants: the object loop on a plant
    taking every period on sub-steps (``n // 4`` plants), the object loop, the Monte Carlo
    loop."""
    duration = mc.PassRule.for_params(c, p).duration
    mc._init(c, p)
    s = mc._WORKER["setup"]
    plants = mc.draw_plants(p, n, 0)
    out = []
    for loop, m, prep in (
        (run_closed_loop, max(1, n // 4), _substeps_only),
        (run_closed_loop, n, None),
        (run_closed_loop_fast, n, None),
    ):
        t0 = time.perf_counter()
        for over in plants[:m]:
            plant = build_plant(dict(p, **over))
            loop(s.controller, prep(plant) if prep else plant, s.reference, duration)
        out.append((time.perf_counter() - t0) / m)
    return out[0], out[1], out[2]


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--samples", type=int, default=1000)
    a = ap.parse_args()
    rows = []
    for name, (cf, pf) in ARMS.items():
        c = controller_params(config_path(cf))
        p = plant_params(config_path(pf))
        sub, obj, fast = _loops(c, p, BASELINE_SAMPLES)
        rep = mc.run_robustness(c, p, a.samples, seed=0, rule=mc.PassRule.for_params(c, p))
        row = {
            "arm": name,
            "controller": cf,
            "plant": pf,
            "samples": a.samples,
            "workers": rep["workers"],
            "wall_s": rep["wall_time_s"],
            "pass_fraction": rep["pass_fraction"],
            "settle_by": rep["rule"]["settle_by"],
            "duration": rep["rule"]["duration"],
            "substeps_only_s_per_sample": sub,
            "object_loop_s_per_sample": obj,
            "mc_loop_s_per_sample": fast,
        }
        rows.append(row)
        print(
            f"{name}: {a.samples} samples in {row['wall_s']:.1f} s ({rep['workers']} workers), "
            f"pass {row['pass_fraction']:.1%}; per sample on one core: sub-steps only "
            f"{sub:.3f} s, object loop {obj:.3f} s, Monte Carlo loop {fast:.3f} s "
            f"({sub / fast:.1f}x)",
            flush=True,
        )
    save("robustness", {"rows": rows, "target_s": TARGET_S, "cpus": os.cpu_count()})
    lines = [
        "# Monte Carlo speed (bench/bench_robustness.py)",
        "",
        f"`flexlink robustness` with {a.samples} samples of the 4 s regulation, seed 0, on all "
        f"{os.cpu_count()} cores of this machine; issue 11's target is {TARGET_S:g} s. The "
        f"baseline, measured in the same run: the first {BASELINE_SAMPLES} drawn plants on one "
        "core through the object loop the nodes run (`run_closed_loop`) and through the Monte "
        "Carlo's loop (`run_closed_loop_fast`: measurement, observer and the plant's ordinary "
        "period inlined, friction events on the plant's event path), and the first "
        f"{BASELINE_SAMPLES // 4} through the object loop with every period on 20 sub-steps (the "
        "plant before issue 11's work); the ratio is that over the Monte Carlo loop. Timing on "
        "this shared 2-core machine varies by up to 2x between runs (docs/design.md lists the "
        "runs of 2026-12-15); the ratios hold within a run.",
        "",
        "| arm | pass rule: within 1 mrad from | wall time | within 60 s | pass "
        "| per sample: sub-steps only | object loop | Monte Carlo loop | ratio |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        lines.append(
            f"| {r['arm']} | {r['settle_by']:g} s of {r['duration']:g} | {r['wall_s']:.1f} s "
            f"| {'yes' if r['wall_s'] <= TARGET_S else 'no'} "
            f"| {r['pass_fraction']:.1%} | {r['substeps_only_s_per_sample'] * 1e3:.0f} ms "
            f"| {r['object_loop_s_per_sample'] * 1e3:.0f} ms | "
            f"{r['mc_loop_s_per_sample'] * 1e3:.0f} ms | "
            f"{r['substeps_only_s_per_sample'] / r['mc_loop_s_per_sample']:.1f}x |"
        )
    DOC.parent.mkdir(parents=True, exist_ok=True)
    DOC.write_text("\n".join(lines) + "\n")
    print(f"wrote {DOC}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
