#!/usr/bin/env python3
"""The re-planned move (``reference.replan``) in real time: issue 44's real-time target.

    python bench/bench_replan.py [--runs 10] [--arms x0.9,x1.1,payload] [--one-core]

Each run is the README's demo setup (``scripts/demo.py``: plant_sim at 1 kHz, fo_smc, the
recorder, separate processes on the wall clock) with the physical link's planned design
(``config/physical/fo_smc_planned.yaml``) and ``reference.replan: true``, plant_sim's arm at
x 0.9, x 1.1 (its EI scaled) or with a 0.05 kg payload at the tip. From fo_smc's log: the slot the
remainder was switched in at (or why the plan as made went on); from the demo's metrics: the tip's
settling within 1 mrad of the target. Each run is judged against the offline re-planned move
switched in at the **same** slot (``Setup.run`` with that handover, the plant's command a period
late as in real time: the node's remainder is planned for its slot, so that is the move it should
equal), within 0.05 s; the offline move at the first slot (0.5 s) is shown beside, the move the
real-time one makes when its job is in time. ``--one-core``: every process on core 0
(``taskset -c 0``). Results: bench/results/replan_rt.json (replan_rt_one_core.json).
"""

from __future__ import annotations

import argparse
import json
import math
import re
import subprocess
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

import yaml  # noqa: E402

from common import ROOT, save  # noqa: E402

PHYSICAL = ROOT / "config" / "physical"
CONTROLLER = PHYSICAL / "fo_smc_planned.yaml"
IDENTIFY = 0.2  # reference.replan_identify [s]
SWITCH = re.compile(r"switched in at ([0-9.]+) s")
DURATION = 3.0


def _plant_over(arm: str) -> dict:
    from flexlink_control.core.params import load_params_file
    from flexlink_control.tools.compare.scenarios import _omega_scaled, _payload

    p = load_params_file(PHYSICAL / "plant_sim.yaml", "plant_sim")
    if arm == "payload":
        return _payload(p, 0.05)
    return _omega_scaled(p, float(arm.lstrip("x")))


def plant_file(arm: str, path: Path) -> Path:
    """plant_sim's file for the arm: the physical link's with the arm's overrides."""
    doc = yaml.safe_load((PHYSICAL / "plant_sim.yaml").read_text())
    p = doc["plant_sim"]["ros__parameters"]
    for key, value in _plant_over(arm).items():
        node = p
        *head, last = key.split(".")
        for h in head:
            node = node.setdefault(h, {})
        node[last] = value
    path.write_text(yaml.safe_dump(doc, sort_keys=False))
    return path


def offline(arm: str, handover: float) -> float | None:
    """The offline re-planned move on the arm, switched in ``handover`` after the
    identification, the command a period late (as plant_sim in real time applies it)."""
    import numpy as np

    from flexlink_control.core.params import load_params_file
    from flexlink_control.sim.loader import Setup
    from flexlink_control.sim.simulate import settling_time
    from flexlink_control.tools.compare.run import plan_params

    c = load_params_file(CONTROLLER, "fo_smc")
    p = load_params_file(PHYSICAL / "plant_sim.yaml", "plant_sim")
    p2 = dict(p, **_plant_over(arm), delay=1.0)
    c, plan = plan_params(c, p2)
    c = dict(
        c,
        **{
            "reference.replan": True,
            "reference.replan_handover": handover,
            "control.delay_periods": 1,
        },
    )
    tr = Setup.from_params(c, p2, scenario="planned").run(DURATION)
    ts = settling_time(tr.t, tr.tip_true - plan.target, 1e-3)
    return float(ts) if np.isfinite(ts) else None


def live(arm: str, work: Path, k: int, one_core: bool) -> dict:
    """One real-time run: its slot (or fallback), its settling, the fitted arm it said."""
    d = work / f"{arm}_{k}"
    plant = plant_file(arm, work / f"plant_{arm}.yaml")
    cmd = [sys.executable, str(ROOT / "scripts" / "demo.py"), "--out", str(d)]
    cmd += ["--scenario", "planned", "--duration", str(DURATION)]
    cmd += ["--controller", str(CONTROLLER), "--plant", str(plant)]
    cmd += ["--set-controller", "reference.replan=true"]
    if one_core:
        cmd = ["taskset", "-c", "0", *cmd]
    r = subprocess.run(cmd, capture_output=True, text=True, timeout=300, cwd=ROOT)
    try:
        m = json.loads((d / "metrics.json").read_text())
        st = json.loads((d / "plant_stats.json").read_text())
    except (OSError, ValueError):
        return {"rc": r.returncode, "error": r.stderr.strip()[-300:]}
    log = (d / "fo_smc.log").read_text() if (d / "fo_smc.log").exists() else ""
    said = [ln.split("]: ", 1)[-1] for ln in log.splitlines() if "re-planned move:" in ln]
    fit = next((s for s in said if "rehearsal" not in s), None)
    sw = SWITCH.search(fit or "")
    try:
        ts = float(m.get("settling_time_target_1mrad"))
    except (TypeError, ValueError):  # (none, or written as a word)
        ts = None
    return {
        "rc": r.returncode,
        "settling_s": None if ts is None or not math.isfinite(ts) else round(ts, 3),
        "switched_at_s": float(sw.group(1)) if sw else None,
        "said": fit,
        "late_fraction": st.get("late_fraction"),
        "errors": [ln.split("]: ", 1)[-1] for ln in log.splitlines() if "[ERROR]" in ln],
    }


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=10)
    ap.add_argument("--arms", default="x0.9,x1.1,payload")
    ap.add_argument("--one-core", action="store_true", help="every process on core 0")
    a = ap.parse_args(argv)
    if a.runs < 1:
        print(f"bench_replan: --runs takes a count >= 1; got {a.runs}")
        return 2
    arms = [s.strip() for s in a.arms.split(",") if s.strip()]
    for arm in arms:
        try:
            _plant_over(arm)
        except ValueError:
            print(f"bench_replan: an arm is x<scale> or payload; got {arm!r}")
            return 2
    out = {"runs": a.runs, "one_core": a.one_core, "arms": {}}
    t0 = time.perf_counter()
    with tempfile.TemporaryDirectory() as tmp:
        for arm in arms:
            first = offline(arm, 0.3)
            cache: dict = {}
            rows = []
            for k in range(a.runs):
                row = live(arm, Path(tmp), k, a.one_core)
                sw = row.get("switched_at_s")
                if sw is not None:
                    h = round(sw - IDENTIFY, 3)
                    if h not in cache:
                        cache[h] = offline(arm, h)
                    row["offline_same_slot_s"] = cache[h]
                    ok = row["settling_s"] is not None and cache[h] is not None
                    row["within_0.05_s"] = bool(ok and abs(row["settling_s"] - cache[h]) <= 0.05)
                rows.append(row)
                print(
                    f"{arm} run {k + 1}/{a.runs}: settled {row.get('settling_s')} s, switched "
                    f"{sw} s (offline there {row.get('offline_same_slot_s')} s); "
                    f"{time.perf_counter() - t0:.0f} s",
                    file=sys.stderr,
                    flush=True,
                )
            out["arms"][arm] = {
                "offline_first_slot_s": first,
                "rows": rows,
                "switched": sum(r.get("switched_at_s") is not None for r in rows),
                "at_first_slot": sum(r.get("switched_at_s") == 0.5 for r in rows),
                "within_0.05_s_of_offline_same_slot": sum(
                    bool(r.get("within_0.05_s")) for r in rows
                ),
                "within_0.05_s_of_offline_first_slot": sum(
                    r.get("settling_s") is not None
                    and first is not None
                    and abs(r["settling_s"] - first) <= 0.05
                    for r in rows
                ),
                "stopped": sum(bool(r.get("errors")) for r in rows),
            }
    out["wall_s"] = round(time.perf_counter() - t0, 1)
    p = save("replan_rt_one_core" if a.one_core else "replan_rt", out)
    for arm, d in out["arms"].items():
        print(
            f"{arm}: offline first slot {d['offline_first_slot_s']} s; switched {d['switched']}/"
            f"{a.runs} (first slot {d['at_first_slot']}); within 0.05 s of offline at the same "
            f"slot {d['within_0.05_s_of_offline_same_slot']}, of the first slot "
            f"{d['within_0.05_s_of_offline_first_slot']}; stopped {d['stopped']}"
        )
    print(f"wrote {p}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
