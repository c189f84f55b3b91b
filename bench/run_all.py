#!/usr/bin/env python3
"""Run every benchmark and write docs/performance.md.

python bench/run_all.py              # everything but the 10-minute soak (about 10 minutes)
python bench/run_all.py --soak       # also the 10-minute soak and the fault run
python bench/run_all.py --report     # only regenerate docs/performance.md from bench/results/
"""

from __future__ import annotations

import argparse
import subprocess
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent


def run(script, *args):
    print(f"== {script} {' '.join(args)}", flush=True)
    subprocess.run([sys.executable, str(HERE / script), *args], check=True, cwd=HERE)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--soak", action="store_true")
    ap.add_argument("--report", action="store_true")
    ap.add_argument("--ros-duration", default="60")
    a = ap.parse_args()
    if not a.report:
        run("bench_step.py")
        run("bench_offline.py")
        run("bench_scaling.py")
        run("bench_lockstep.py")
        run("bench_ros_loop.py", "--duration", a.ros_duration)
        run("bench_record.py", "--duration", a.ros_duration)
        run("bench_beam.py")
        run("bench_plan.py")
        run("bench_cluster.py")
        if a.soak:
            run("soak.py", "--duration", "600")
            run("soak.py", "--duration", "60", "--fault")
    run("report.py")


if __name__ == "__main__":
    main()
