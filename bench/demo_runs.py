#!/usr/bin/env python3
"""The README's demo, N times in a row: how many settle, how fast, what the bag kept.

Each run is ``scripts/demo.py`` (plant_sim realtime at 1 kHz, fo_smc, the recorder; separate
processes) as a user starts it. Per run: the demo's exit status, the settling time against the
offline loop's (target: within offline + 0.05 s), plant_sim's late commands, fo_smc's withheld
answers, and the recorder's losses per topic (from the publishers' sequence numbers). Options:
``--runs N``, ``--busy`` (a CPU-bound Python program at normal priority beside every run),
``--prefix "taskset -c 0"`` (every process on one core), ``--friction`` (issue 35's real-time
friction scenario: the physical link with 0.02 N m of hub Coulomb friction and 0.03 breakaway,
from rest at the starts of ``FRICTION_STARTS`` below pi/4 in turn, fo_smc with the dither and the
compensation of the identified friction; judged within 1.5x the same start's frictionless
offline time, the target of issue 35). Results in
bench/results/demo_runs[_friction][_busy][_onecore].json; ``bench/report.py`` puts them in
docs/performance.md.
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

from common import ROOT, save

#: issue 35's friction scenario: the physical link's configs, the friction, fo_smc's answer to it
PHYS = ROOT / "config/physical"
FRICTION_PLANT = {"friction.coulomb": 0.02, "friction.stiction": 0.03}
FRICTION_CONTROL = {
    "control.dither_amplitude": 0.05,
    "control.dither_frequency": 100.0,
    "control.friction_compensation": 0.02,
}
#: rest this far below the target pi/4 [rad] (the hunting starts of docs/design.md among them)
FRICTION_STARTS = (0.005, 0.02, 0.05, 0.1, 0.2, 0.39, 0.6)


def _rest(offset: float) -> list[float]:
    """At rest, the link straight (plant_sim pads initial_state with zeros)."""
    return [math.pi / 4 - offset]


def friction_args(offset: float) -> list[str]:
    """scripts/demo.py's arguments for the friction scenario from rest ``offset`` below."""
    args = ["--controller", str(PHYS / "fo_smc.yaml"), "--plant", str(PHYS / "plant_sim.yaml")]
    for k, v in FRICTION_PLANT.items():
        args += ["--set-plant", f"{k}={v}"]
    args += ["--set-plant", f"initial_state={_rest(offset)}"]
    for k, v in FRICTION_CONTROL.items():
        args += ["--set-controller", f"{k}={v}"]
    return args


def offline_friction(offset: float) -> tuple[float, float]:
    """(with friction, frictionless) offline settling times [s] from rest ``offset`` below, the
    node loop with the realtime plant's one period of command delay."""
    from flexlink_control.sim.loader import Setup
    from flexlink_control.sim.simulate import metrics

    out = []
    for plant, ctrl in ((FRICTION_PLANT, FRICTION_CONTROL), ({}, {})):
        s = Setup.from_files(
            PHYS / "fo_smc.yaml",
            PHYS / "plant_sim.yaml",
            scenario="regulation",
            controller_overrides=ctrl,
            plant_overrides={**plant, "initial_state": _rest(offset), "delay": 1.0},
        )
        out.append(float(metrics(s.run(4.0, node_loop=True))["settling_time_1mrad"]))
    return out[0], out[1]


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


def one(out: Path, prefix: list[str], extra: list[str] = ()) -> dict:
    t0 = time.monotonic()
    r = subprocess.run(
        prefix
        + [sys.executable, str(ROOT / "scripts" / "demo.py"), "--out", str(out)]
        + list(extra),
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
    ap.add_argument("--friction", action="store_true", help="issue 35's friction scenario")
    a = ap.parse_args()
    prefix = a.prefix.split()
    if a.friction:
        return friction_runs(a, prefix)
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
        "demo_runs" + ("_busy" if a.busy else "") + ("_onecore" if a.prefix else ""),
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


def friction_runs(a, prefix: list[str]) -> None:
    """The friction scenario, the starts in turn: settled within 1.5x the frictionless time."""
    offline = {d: offline_friction(d) for d in FRICTION_STARTS}
    rows = []
    busy = None
    if a.busy:
        busy = subprocess.Popen(prefix + [sys.executable, "-c", "while True: pass"])
    try:
        _friction_loop(a, prefix, offline, rows)
    finally:
        if busy is not None:
            busy.kill()
    ok = sum(r["within_target"] for r in rows)
    print(f"{ok} of {len(rows)} settled within 1.5x the frictionless offline time")
    save(
        friction_result_name(a.prefix, a.busy),
        {
            "prefix": a.prefix,
            "busy": a.busy,
            "plant": FRICTION_PLANT,
            "controller": FRICTION_CONTROL,
            "runs": rows,
            "within_target": ok,
        },
    )


def friction_result_name(prefix: str, busy: bool) -> str:
    """demo_runs_friction[_busy][_onecore]: the results file of a setting."""
    return "demo_runs_friction" + ("_busy" if busy else "") + ("_onecore" if prefix else "")


def _friction_loop(a, prefix: list[str], offline: dict, rows: list) -> None:
    for i in range(a.runs):
        d = FRICTION_STARTS[i % len(FRICTION_STARTS)]
        fr, free = offline[d]
        out = Path(tempfile.mkdtemp(prefix="demo-friction-"))
        row = one(out, prefix, friction_args(d))
        row.update(start_below_rad=d, offline_s=fr, frictionless_offline_s=free)
        row["within_target"] = (
            row.get("settling_s") is not None and row["settling_s"] <= 1.5 * free
        )
        rows.append(row)
        print(
            f"run {i + 1}/{a.runs} from {d:g} rad below: rc {row['rc']}, settled "
            + (f"{row['settling_s']:.3f} s" if row.get("settling_s") is not None else "never")
            + f" (offline {fr:.3f} s, frictionless {free:.3f} s), late "
            f"{100 * (row.get('late_fraction') or 0):.1f} %, withheld {row.get('withheld')}",
            flush=True,
        )


if __name__ == "__main__":
    main()
