#!/usr/bin/env python3
"""``flexlink doctor``'s verdict, repeated, against what the README's demo does on the machine.

Runs ``flexlink doctor --json`` ``--runs`` times in a row (each: the shipped files, its default
trials: the recorder beside the nodes, 3 trials a rate) and the README's demo (scripts/demo.py,
plant_sim + fo_smc + recorder) ``--demos`` times, on a quiet machine. Judged (issue 42): the
doctor's runs agree (the same ``holds_at_hz`` every time), and agree with the demo: a doctor that
says 1000 Hz holds, on a machine where the demo settles within 0.05 s of the offline loop with
at most 2 % late commands; one that says it does not, where the demo misses that. Results in
bench/results/doctor.json. ``BENCH_PREFIX="taskset -c 0"`` runs every process on one core.
"""

from __future__ import annotations

import argparse
import json
import os
import re
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from demo_runs import offline_settling

from common import ROOT, ros_env, save

PREFIX = os.environ.get("BENCH_PREFIX", "").split()


def doctor_once(tmp: Path, k: int) -> dict:
    out = tmp / f"doctor{k}.json"
    t0 = time.monotonic()
    r = subprocess.run(
        PREFIX + [sys.executable, "-m", "flexlink_control.cli", "doctor", "--json", str(out)],
        capture_output=True,
        text=True,
        env=ros_env(),
        timeout=900,
    )
    d = json.loads(out.read_text()) if out.exists() else {}
    return {
        "exit": r.returncode,
        "holds_at_hz": d.get("holds_at_hz"),
        "verdict": d.get("verdict", r.stderr[-300:]),
        "rates": [
            {k: v[k] for k in ("rate_hz", "late_or_withheld", "per_trial", "holds")}
            for v in d.get("rates", [])
        ],
        "seconds": round(time.monotonic() - t0, 1),
    }


def demo_once(tmp: Path, k: int, off: float) -> dict:
    out = tmp / f"demo{k}"
    r = subprocess.run(
        PREFIX + [sys.executable, str(ROOT / "scripts" / "demo.py"), "--out", str(out)],
        capture_output=True,
        text=True,
        env=ros_env(),
        timeout=900,
    )
    text = r.stdout + r.stderr
    m = re.search(r"from t = ([0-9.]+) s on", text)
    late = re.search(r"(\d+) measurements at .*?, (\d+) late commands", text)
    n, nl = (int(late.group(1)), int(late.group(2))) if late else (None, None)
    return {
        "exit": r.returncode,
        "settling_s": float(m.group(1)) if m else None,
        "settling_offline_s": off,
        "late_fraction": (nl / n) if n else None,
    }


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=5, help="doctor runs (default 5)")
    ap.add_argument("--demos", type=int, default=3, help="demo runs (default 3)")
    a = ap.parse_args()
    if a.runs < 1 or a.demos < 0:
        print("error: --runs must be >= 1 and --demos >= 0", file=sys.stderr)
        return 2
    tmp = Path(tempfile.mkdtemp(prefix="bench_doctor_"))
    docs, demos = [], []
    for k in range(a.runs):
        d = doctor_once(tmp, k)
        docs.append(d)
        print(f"doctor {k + 1}/{a.runs}: {d['verdict']} ({d['seconds']} s)", flush=True)
    off = offline_settling() if a.demos else None
    for k in range(a.demos):
        d = demo_once(tmp, k, off)
        demos.append(d)
        print(f"demo {k + 1}/{a.demos}: {json.dumps(d)}", flush=True)
    verdicts = {d["holds_at_hz"] for d in docs}
    same = len(verdicts) == 1
    demo_holds = [
        d["exit"] == 0
        and d["late_fraction"] is not None
        and d["late_fraction"] <= 0.02
        and d["settling_s"] is not None
        and d["settling_s"] <= d["settling_offline_s"] + 0.05
        for d in demos
    ]
    says_holds = docs[0]["holds_at_hz"] == 1000.0
    agrees = all(h == says_holds for h in demo_holds)
    res = {
        "prefix": " ".join(PREFIX),
        "doctor": docs,
        "demo": demos,
        "same_verdict": same,
        "demo_agrees": agrees,
    }
    save("doctor" + ("_one_core" if PREFIX else ""), res)
    print(
        f"doctor: {a.runs} runs, verdicts {sorted(map(str, verdicts))} (same: {same}); demo held "
        f"in {sum(demo_holds)} of {len(demos)} (agrees with the doctor: {agrees})"
    )
    return 0 if same and agrees else 1


if __name__ == "__main__":
    sys.exit(main())
