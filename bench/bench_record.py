#!/usr/bin/env python3
"""flexlink record over a 60 s realtime run at 1 kHz: the count in the bag against the count
published.
"""

from __future__ import annotations

import argparse
import json
import re
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from common import fo_smc_cmd, plant_cmd, ros_env, save

PY = sys.executable


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--duration", type=float, default=60.0)
    a = ap.parse_args()
    tmp = Path(tempfile.mkdtemp())
    env = ros_env()
    ctrl = subprocess.Popen(
        fo_smc_cmd(),
        env=env,
        stdout=open(tmp / "ctrl.log", "w"),
        stderr=subprocess.STDOUT,
    )
    ready = tmp / "ready"
    rec = subprocess.Popen(
        [
            PY,
            "-m",
            "flexlink_control.cli",
            "record",
            "--out",
            str(tmp / "bag"),
            "--ready-file",
            str(ready),
            "--json",
            "--wait-publishers",
            "/fo_smc/signals",
            "/effort_controller/commands",
        ],
        env=env,
        stdout=subprocess.PIPE,
        stderr=open(tmp / "rec.log", "w"),
        text=True,
    )
    while not ready.exists():
        time.sleep(0.05)
    subprocess.run(
        plant_cmd(
            f"duration:={a.duration}", f"stats_file:={tmp / 'stats.json'}", "min_subscribers:=2"
        ),
        env=env,
        capture_output=True,
        text=True,
    )
    ctrl.send_signal(signal.SIGINT)
    ctrl.wait(15)
    time.sleep(1.0)
    rec.send_signal(signal.SIGINT)
    out, _ = rec.communicate(timeout=60)
    counts = json.loads(out.strip().splitlines()[-1])
    # the telemetry comes in batches of samples: count the samples the bag holds
    from flexlink_control.io.bagreport import read_run

    run = read_run(tmp / "bag")
    counts["/fo_smc/signals"] = int(run["t"].size)
    counts["/plant_sim/ground_truth"] = int(np.count_nonzero(np.isfinite(run["theta"])))
    st = json.loads((tmp / "stats.json").read_text())
    log = (tmp / "ctrl.log").read_text()
    pub = dict((k, int(v)) for k, v in re.findall(r"(\w+)=(\d+)", log.strip().splitlines()[-1]))
    published = {
        "/joint_states": st["measurements"],
        "/plant_sim/ground_truth": st["measurements"],
        "/effort_controller/commands": pub["commands"],
        "/fo_smc/signals": pub["signals"],
    }
    res = {
        "duration_s": a.duration,
        "recorded": counts,
        "published": published,
        "lost": {t: published[t] - counts.get(t, 0) for t in published},
        "bag_bytes": sum(f.stat().st_size for f in (tmp / "bag").iterdir()),
    }
    save("record", res)
    print(
        f"record {a.duration:g} s at 1 kHz: "
        + ", ".join(f"{t} {counts.get(t, 0)}/{published[t]}" for t in published)
        + f"; bag {res['bag_bytes'] / 1e6:.1f} MB"
    )


if __name__ == "__main__":
    main()
