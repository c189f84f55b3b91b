#!/usr/bin/env python3
"""CPU per sample at 1 kHz, each node beside the bare rclpy floor, in the same run.

Every configuration runs a plant (plant_sim realtime, or the bare 1 kHz publisher
``bare_plant.py``) against an answering node (fo_smc, or the bare echo ``echo_node.py`` /
``echo_waitset.py``); the CPU (utime + stime) of both processes is read over a window of
--window seconds, 1 s after the plant starts. Targets (issue 34): fo_smc at most 1.3x a bare
echo's CPU, plant_sim at most 1.3x the bare publisher's. Results in bench/results/loop_cpu.json
and docs/performance.md. ``BENCH_PREFIX="taskset -c 0"`` runs every process on one core.
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
from pathlib import Path

from loopcpu import measure

from common import ROOT, fo_smc_cmd, plant_cmd, ros_env, save

PY = sys.executable
PREFIX = os.environ.get("BENCH_PREFIX", "").split()


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--window", type=float, default=5.0)
    ap.add_argument("--repeat", type=int, default=2)
    a = ap.parse_args()
    dur = a.window + 3.0
    echo_ev = [PY, str(ROOT / "bench" / "echo_node.py"), "events"]
    echo_ws = [PY, str(ROOT / "bench" / "echo_waitset.py")]
    bare = [PY, str(ROOT / "bench" / "bare_plant.py"), str(dur)]
    configs = [
        ("echo (EventsExecutor) vs bare plant", echo_ev, bare),
        ("echo (wait set) vs bare plant", echo_ws, bare),
        ("echo (EventsExecutor) vs plant_sim", echo_ev, None),
        ("fo_smc vs plant_sim", fo_smc_cmd(), None),
        ("fo_smc, no ~/signals, vs plant_sim", fo_smc_cmd("publish_signals:=false"), None),
    ]
    runs = []
    for rep in range(a.repeat):
        for name, ans, plant in configs:
            tmp = Path(tempfile.mkdtemp())
            st = tmp / "stats.json"
            pc = plant or plant_cmd(
                f"duration:={dur}", f"stats_file:={st}", "wait_for_controller:=60.0"
            )
            r = measure(PREFIX + ans, PREFIX + pc, ros_env(), window=a.window, stats_file=st)
            r.pop("plant_log", None)
            r["name"], r["repeat"] = name, rep
            late = r.get("plant_stats", {}).get("late_fraction")
            print(
                f"{name:38s} answer {100 * r.get('answer_cpu', 0):5.1f} %  plant "
                f"{100 * r.get('plant_cpu', 0):5.1f} %  late "
                + ("-" if late is None else f"{100 * late:.2f} %"),
                flush=True,
            )
            runs.append(r)

    def mean(name, key):
        v = [r[key] for r in runs if r["name"] == name and r.get("ok")]
        return sum(v) / len(v) if v else float("nan")

    echo = mean("echo (EventsExecutor) vs bare plant", "answer_cpu")
    echo_w = mean("echo (wait set) vs bare plant", "answer_cpu")
    bare_p = mean("echo (EventsExecutor) vs bare plant", "plant_cpu")
    fo = mean("fo_smc vs plant_sim", "answer_cpu")
    ps = mean("echo (EventsExecutor) vs plant_sim", "plant_cpu")
    summary = {
        "fo_smc_vs_echo_events": fo / echo,
        "fo_smc_vs_echo_waitset": fo / echo_w,
        "plant_sim_vs_bare_plant": ps / bare_p,
        "cpu": {"echo_events": echo, "echo_waitset": echo_w, "bare_plant": bare_p},
    }
    summary["cpu"].update({"fo_smc": fo, "plant_sim": ps})
    print(
        f"fo_smc {fo / echo:.2f}x the EventsExecutor echo, {fo / echo_w:.2f}x the wait-set echo "
        f"(target 1.3x); plant_sim {ps / bare_p:.2f}x the bare plant (target 1.3x)"
    )
    save(
        "loop_cpu",
        {
            "window_s": a.window,
            "prefix": " ".join(PREFIX),
            "runs": runs,
            "summary": summary,
            "targets": {"fo_smc_vs_echo": 1.3, "plant_sim_vs_bare_plant": 1.3},
        },
    )


if __name__ == "__main__":
    main()
