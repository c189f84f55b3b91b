#!/usr/bin/env python3
"""The ROS loop at 1 kHz, realtime, separate processes: latency, late commands, jitter.

Each configuration runs plant_sim (realtime, 1 kHz) against one answering node
for --duration seconds; the first is the floor, a minimal rclpy echo node on
the same topics and QoS.  Latency is measured at the plant: measurement
publish to command receipt (perf_counter in one process).
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

from common import ROOT, fo_smc_cmd, plant_cmd, ros_env, save

PY = sys.executable
PREFIX_A = os.environ.get("BENCH_PREFIX_ANSWER", "").split()
PREFIX_P = os.environ.get("BENCH_PREFIX_PLANT", "").split()


def run(name, answer_cmd, duration, plant_over=()):
    tmp = Path(tempfile.mkdtemp())
    env = ros_env()
    stats = tmp / "stats.json"
    ans = subprocess.Popen(
        PREFIX_A + answer_cmd,
        env=env,
        stdout=open(tmp / "answer.log", "w"),
        stderr=subprocess.STDOUT,
    )
    cmd = plant_cmd(f"duration:={duration}", f"stats_file:={stats}", "wait_for_controller:=60.0")
    cmd += list(plant_over)
    plant = subprocess.run(
        PREFIX_P + cmd, env=env, capture_output=True, text=True, timeout=duration * 3 + 120
    )
    ans.send_signal(2)
    try:
        ans.wait(10)
    except subprocess.TimeoutExpired:
        ans.kill()
    if plant.returncode != 0:
        raise RuntimeError(plant.stdout + plant.stderr)
    st = json.loads(stats.read_text())
    st.pop("final_state", None)
    st["name"] = name
    print(
        f"{name:42s} rate {st['measurement_rate_hz']:.1f} Hz, late {st['late_commands']} "
        f"({100 * st['late_fraction']:.3f} %), "
        f"latency p50 {st['latency_p50_us']:.0f} p99 {st['latency_p99_us']:.0f} max "
        f"{st['latency_max_us']:.0f} us, "
        f"period jitter std {st['period_jitter_std_us']:.1f} us",
        flush=True,
    )
    return st


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--duration", type=float, default=60.0)
    a = ap.parse_args()
    ctrl = fo_smc_cmd()
    only = os.environ.get("BENCH_ONLY")
    configs = [
        ("floor: echo node, EventsExecutor", [PY, str(ROOT / "bench" / "echo_node.py"), "events"]),
        ("fo_smc, SingleThreadedExecutor (default: source lock by GID)", ctrl),
        ("fo_smc, EventsExecutor", ctrl + ["-p", "executor:=events"]),
        (
            "fo_smc, EventsExecutor, no ~/signals",
            ctrl + ["-p", "executor:=events", "-p", "publish_signals:=false"],
        ),
        (
            "floor: echo node, SingleThreadedExecutor",
            [PY, str(ROOT / "bench" / "echo_node.py"), "single"],
        ),
        (
            "floor: echo node, hand-written wait-set loop",
            [PY, str(ROOT / "bench" / "echo_waitset.py")],
        ),
    ]
    if only:
        configs = [configs[int(i)] for i in only.split(",")]
    results = [run(n, c, a.duration) for n, c in configs]
    floor = results[0]
    for r in results:
        r["p99_vs_floor"] = r["latency_p99_us"] / floor["latency_p99_us"]
        r["p50_vs_floor"] = r["latency_p50_us"] / floor["latency_p50_us"]
    save(
        "ros_loop",
        {
            "duration_s": a.duration,
            "runs": results,
            "targets": {"late_fraction": 0.001, "p99_vs_floor": 1.1},
        },
    )
    return results


if __name__ == "__main__":
    main()
