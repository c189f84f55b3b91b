#!/usr/bin/env python3
"""The README's demo, N times in a row: how many settle, how fast, what the bag kept.

Each run is ``scripts/demo.py`` (plant_sim realtime at 1 kHz, fo_smc, the recorder; separate
processes) as a user starts it. Per run: the demo's exit status, the settling time against the
offline loop's (target: within offline + 0.05 s), plant_sim's late commands, fo_smc's withheld
answers, and the recorder's losses per topic (from the publishers' sequence numbers). Options:
``--runs N``, ``--busy`` (a CPU-bound Python program at normal priority beside every run),
``--prefix "taskset -c 0"`` (every process on one core). Results in
bench/results/demo_runs[_busy].json; ``bench/report.py`` puts them in docs/performance.md.
"""

from __future__ import annotations

import argparse
import json
import re
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from common import ROOT, save


def offline_settling() -> float:
    """The offline loop's settling time of the demo's setup (1 period of command delay)."""
    from flexlink_control.sim.loader import Setup
    from flexlink_control.sim.simulate import metrics

    s = Setup.from_files(
        ROOT / "config/fo_smc.yaml",
        ROOT / "config/plant_sim.yaml",
        scenario="regulation",
        plant_overrides={"delay": 1.0},  # plant_sim realtime: a command acts from the next tick
    )
    return float(metrics(s.run(4.0, node_loop=True))["settling_time_1mrad"])


def one(out: Path, prefix: list[str]) -> dict:
    t0 = time.monotonic()
    r = subprocess.run(
        prefix + [sys.executable, str(ROOT / "scripts" / "demo.py"), "--out", str(out)],
        capture_output=True,
        text=True,
        timeout=600,
    )
    row = {"rc": r.returncode, "wall_s": time.monotonic() - t0, "stderr": r.stderr[-2000:]}
    try:
        m = json.loads((out / "metrics.json").read_text())
        st = json.loads((out / "plant_stats.json").read_text())
    except (OSError, ValueError):
        return row
    s = m.get("settling_time_1mrad")
    row["settling_s"] = s if isinstance(s, (int, float)) else None
    row["late_fraction"] = st.get("late_fraction")
    row["measurements"] = st.get("measurements")
    row["bag_measurements"] = m.get("timing", {}).get("measurements")
    row["bag_steps"] = m.get("timing", {}).get("controller_steps")
    log = (out / "fo_smc.log").read_text() if (out / "fo_smc.log").exists() else ""
    w = re.search(r"(\d+) stale answers withheld", log)
    row["withheld"] = int(w.group(1)) if w else None
    row["hold_stop"] = "the loop is not held" in log
    rec = (out / "record.log").read_text() if (out / "record.log").exists() else ""
    row["recorder_losses"] = [ln for ln in rec.splitlines() if "lost" in ln]
    row["recorded"] = next((ln for ln in rec.splitlines() if ln.startswith("recorded ")), "")
    return row


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--runs", type=int, default=20)
    ap.add_argument("--busy", action="store_true")
    ap.add_argument("--prefix", default="")
    a = ap.parse_args()
    prefix = a.prefix.split()
    off = offline_settling()
    busy = None
    if a.busy:
        busy = subprocess.Popen(prefix + [sys.executable, "-c", "while True: pass"])
    rows = []
    try:
        for i in range(a.runs):
            out = Path(tempfile.mkdtemp(prefix="demo-run-"))
            row = one(out, prefix)
            row["within_target"] = (
                row.get("settling_s") is not None and row["settling_s"] <= off + 0.05
            )
            rows.append(row)
            print(
                f"run {i + 1}/{a.runs}: rc {row['rc']}, settled "
                + (f"{row['settling_s']:.3f} s" if row.get("settling_s") is not None else "never")
                + f" (offline {off:.3f} s), late {100 * (row.get('late_fraction') or 0):.1f} %, "
                f"withheld {row.get('withheld')}, recorder losses "
                f"{len(row.get('recorder_losses', []))}",
                flush=True,
            )
    finally:
        if busy is not None:
            busy.kill()
    ok = sum(r["within_target"] for r in rows)
    tb = sum(1 for r in rows if "Traceback" in r.get("stderr", ""))
    lossy = sum(1 for r in rows if r.get("recorder_losses"))
    print(
        f"{ok} of {len(rows)} settled within offline + 0.05 s ({off:.3f} s); {tb} tracebacks; "
        f"{lossy} runs with recorder losses"
    )
    save(
        "demo_runs_busy" if a.busy else "demo_runs",
        {
            "offline_settling_s": off,
            "prefix": a.prefix,
            "busy": a.busy,
            "runs": rows,
            "within_target": ok,
            "tracebacks": tb,
            "runs_with_losses": lossy,
        },
    )


if __name__ == "__main__":
    main()
