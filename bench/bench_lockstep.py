#!/usr/bin/env python3
"""Lockstep throughput: simulated seconds per wall second, plant_sim + fo_smc as processes."""

from __future__ import annotations

import json
import subprocess
import tempfile
from pathlib import Path

from common import fo_smc_cmd, plant_cmd, ros_env, save


def run(duration, executor):
    tmp = Path(tempfile.mkdtemp())
    env = ros_env()
    stats = tmp / "stats.json"
    ctrl = subprocess.Popen(
        fo_smc_cmd("use_sim_time:=true", f"executor:={executor}"),
        env=env,
        stdout=open(tmp / "ctrl.log", "w"),
        stderr=subprocess.STDOUT,
    )
    plant = subprocess.run(
        plant_cmd(
            "timing:=lockstep",
            f"duration:={duration}",
            f"stats_file:={stats}",
            f"executor:={executor}",
        ),
        env=env,
        capture_output=True,
        text=True,
        timeout=600,
    )
    ctrl.send_signal(2)
    ctrl.wait(10)
    if plant.returncode != 0:
        raise RuntimeError(plant.stdout + plant.stderr)
    st = json.loads(stats.read_text())
    return {
        "executor": executor,
        "simulated_s": st["simulated_seconds"],
        "wall_s": st["wall_seconds"],
        "x_realtime": st["simulated_seconds"] / st["wall_seconds"],
        "latency_p50_us": st["latency_p50_us"],
        "latency_p99_us": st["latency_p99_us"],
    }


def main(duration=10.0):
    runs = [run(duration, e) for e in ("events", "single")]
    for r in runs:
        print(
            f"lockstep ({r['executor']}): {r['simulated_s']:.1f} simulated s in {r['wall_s']:.2f} "
            f"s = {r['x_realtime']:.2f}x real time; round trip p50 {r['latency_p50_us']:.0f} us"
        )
    save("lockstep", {"runs": runs, "target_x_realtime": 2.0})
    return runs


if __name__ == "__main__":
    main()
