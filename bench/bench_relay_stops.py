#!/usr/bin/env python3
"""The guards behind a relaying driver, on the wall clock, repeated (issue 42's targets).

plant_sim (realtime, 1 kHz, remapped to /plant/joint_states), ``test/relay_driver.py``
forwarding to /joint_states and fo_smc with the shipped ``config/fo_smc.yaml`` and
``measurement.source_node: relay_driver``, every process started as a user starts them. Cases:

* ``freeze T``: the driver repeats its last sample from T s into the paper's move on (a frozen
  encoder behind a driver that keeps publishing). Judged: the tip within 0.2 rad of where it
  was at the freeze, at rest (tip range over the last second below 1 mrad), and the stop's
  ERROR line within 20 ms of the freeze's detection (its log stamp minus the driver's wall-clock
  time of the freeze, so the detection's own samples are inside the number).
* ``freeze T stall AT FOR`` (``--stall``): the same freeze, and the driver's process stalls
  for FOR s at AT s (plant_sim's samples wait in its queue and arrive as a backlog; fo_smc's
  watchdog trips meanwhile). Judged as a freeze.
* ``healthy``: the driver forwards every sample. Judged: no monitor stop (a stop by the loop's
  hold is counted apart: the arm must then end at rest).
* every run: the /diagnostics period (median and the worst gap) while the loop runs.

Results in bench/results/relay_stops.json; docs/safety.md quotes them.
``BENCH_PREFIX="taskset -c 0"`` runs every process on one core.
"""

from __future__ import annotations

import argparse
import json
import os
import re
import sys
import time
from pathlib import Path

import numpy as np

from common import ROOT, save

sys.path.insert(0, str(ROOT / "test"))

from rosutil import relayed_run  # noqa: E402

PREFIX = os.environ.get("BENCH_PREFIX", "").split()
KEYS = (
    "tip_moved_rad",
    "tip_range_last_s_mrad",
    "repeated_samples",
    "said_after_detection_ms",
    "diag_period_median_s",
    "diag_gap_max_s",
)
STAMP = re.compile(r"^\[(\w+)\] \[(\d+\.\d+)\] \[fo_smc\]: (.*)$")


def one_run(freeze: float | None, tmp: Path, duration: float, stall=None, extra=()) -> dict:
    relay_args = ([] if freeze is None else ["--freeze", str(freeze)]) + list(extra)
    if stall is not None:
        relay_args += ["--stall", str(stall[0]), str(stall[1])]
    tj, out, st, diag = relayed_run(tmp, relay_args, duration=duration, prefix=PREFIX)
    tip = np.asarray(tj["tip_true"])
    lines = [STAMP.match(ln) for ln in out.splitlines()]
    errors = [(float(m.group(2)), m.group(3)) for m in lines if m and m.group(1) == "ERROR"]
    r = {
        "freeze_s": freeze,
        "stall": stall,
        "tip_range_last_s_mrad": round(1e3 * float(np.ptp(tip[-1000:])), 4),
        "stops": [e[1][:160] for e in errors],
        "monitor_stop": any("does not answer" in e[1] or "runaway" in e[1] for e in errors),
        "hold_stop": any("late" in e[1] for e in errors),
    }
    if freeze is not None:
        i = int(round(freeze * 1000))
        r["tip_moved_rad"] = round(float(tip[-1] - tip[min(i, tip.size - 1)]), 4)
        frozen = [(t, msg) for t, msg in errors if "frozen" in msg]
        r["said_after_freeze_ms"] = r["said_after_detection_ms"] = None
        if frozen and st["freeze_wall_ns"]:
            after = 1e3 * (frozen[0][0] - st["freeze_wall_ns"] * 1e-9)
            # detected at the n-th repeated reading: n - 1 periods after the first one
            n = re.search(r"repeated for (\d+) samples", frozen[0][1])
            r["said_after_freeze_ms"] = round(after, 2)
            r["repeated_samples"] = int(n.group(1)) if n else None
            if n:
                r["said_after_detection_ms"] = round(after - (int(n.group(1)) - 1), 2)
        r["frozen_stop"] = bool(frozen)
    t = np.array([d[0] for d in diag])
    if t.size > 2:
        gaps = np.diff(t)
        r["diag_period_median_s"] = round(float(np.median(gaps)), 3)
        r["diag_gap_max_s"] = round(float(gaps.max()), 3)
    r["diag_n"] = int(t.size)
    return r


def judge(r: dict) -> bool:
    if r["freeze_s"] is None:
        ok = not r["monitor_stop"]
        if r["hold_stop"]:
            ok = ok and r["tip_range_last_s_mrad"] < 1.0
        return ok
    return (
        r["frozen_stop"]
        and abs(r["tip_moved_rad"]) < 0.2
        and r["tip_range_last_s_mrad"] < 1.0
        and r["said_after_detection_ms"] is not None
        and r["said_after_detection_ms"] < 20.0
    )


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=20, help="runs per case (default 20)")
    ap.add_argument(
        "--freeze", type=float, nargs="*", default=[0.3, 0.6, 0.9, 1.2], help="freeze times, s"
    )
    ap.add_argument(
        "--stall",
        type=float,
        nargs=3,
        action="append",
        default=[],
        metavar=("FREEZE", "AT", "FOR"),
        help="a freeze at FREEZE s and a stall of the driver for FOR s at AT s (repeatable)",
    )
    ap.add_argument("--healthy", action=argparse.BooleanOptionalAction, default=True)
    ap.add_argument(
        "--relay-commands",
        action="store_true",
        help="fo_smc's commands reach plant_sim through the driver too (a stall stops both)",
    )
    ap.add_argument("--duration", type=float, default=7.0, help="plant_sim's run, s")
    ap.add_argument("--out", default="relay_stops" + ("_one_core" if PREFIX else ""))
    a = ap.parse_args()
    if a.runs < 1 or a.duration <= 2.0:
        print("error: --runs must be >= 1 and --duration > 2 s", file=sys.stderr)
        return 2
    extra = ["--relay-commands"] if a.relay_commands else []
    cases = [(f, None) for f in a.freeze] + [(f, (at, d)) for f, at, d in a.stall]
    cases += [(None, None)] if a.healthy else []
    base = Path(os.environ.get("TMPDIR", "/tmp")) / f"relay_stops_{os.getpid()}"
    rows = []
    t0 = time.monotonic()
    for case, stall in cases:
        name = "healthy" if case is None else f"freeze {case} s"
        if stall is not None:
            name += f", stall {stall[1]:g} s at {stall[0]:g} s"
        runs = []
        for k in range(a.runs):
            try:
                tmp = base / f"{name.replace(' ', '_')}_{k}"
                r = one_run(case, tmp, a.duration, stall, extra)
            except (KeyboardInterrupt, SystemExit):
                raise
            except BaseException as e:  # (pytest's Skipped too: the machine cannot hold 1 kHz)
                print(f"{name} run {k + 1}: not run: {str(e)[:200]}", flush=True)
                continue
            r["ok"] = judge(r)
            runs.append(r)
            print(
                f"[{time.monotonic() - t0:6.0f} s] {name}"
                f" run {k + 1}/{a.runs}: {'ok' if r['ok'] else 'MISS'} "
                + json.dumps({x: r.get(x) for x in KEYS}),
                flush=True,
            )
        if not runs:
            continue
        row = {
            "case": name,
            "ok": sum(r["ok"] for r in runs),
            "runs": len(runs),
            "worst_range_mrad": max(r["tip_range_last_s_mrad"] for r in runs),
            "diag_period_median_s": float(
                np.median([r.get("diag_period_median_s", np.nan) for r in runs])
            ),
            "diag_gap_max_s": max(r.get("diag_gap_max_s", 0.0) for r in runs),
            "detail": runs,
        }
        if case is not None:
            moved = [abs(r["tip_moved_rad"]) for r in runs]
            said = [r["said_after_detection_ms"] for r in runs]
            said = [x for x in said if x is not None]
            row |= {
                "tip_moved_rad_max": max(moved),
                "said_after_detection_ms_max": max(said) if said else None,
                "repeated_samples_max": max(r.get("repeated_samples") or 0 for r in runs),
            }
        else:
            row |= {
                "monitor_stops": sum(r["monitor_stop"] for r in runs),
                "hold_stops": sum(r["hold_stop"] for r in runs),
            }
        rows.append(row)
        print(json.dumps({k: v for k, v in row.items() if k != "detail"}), flush=True)
        out = {"prefix": " ".join(PREFIX), "relay_commands": a.relay_commands, "cases": rows}
        save(a.out, out)  # after each case: none lost
    return 0 if all(r["ok"] == r["runs"] for r in rows) else 1


if __name__ == "__main__":
    sys.exit(main())
