"""Shared helpers of the benchmarks: the shipped configs, timing statistics, machine info."""

from __future__ import annotations

import datetime
import json
import os
import platform
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

import numpy as np  # noqa: E402

from flexlink_control.assembly import build_controller, build_design, build_reference  # noqa: E402
from flexlink_control.loader import build_plant  # noqa: E402
from flexlink_control.params import load_params_file  # noqa: E402

RESULTS = ROOT / "bench" / "results"


def configs():
    c = load_params_file(ROOT / "config/fo_smc.yaml", "fo_smc")
    p = load_params_file(ROOT / "config/plant_sim.yaml", "plant_sim")
    return c, p


def shipped(mode="regulation"):
    c, p = configs()
    c["reference.mode"] = mode
    d = build_design(c)
    return d, build_controller(d, c), build_plant(p), build_reference(c)


def stats_us(samples_s) -> dict:
    a = np.asarray(samples_s) * 1e6
    return {
        "median_us": float(np.median(a)),
        "p99_us": float(np.percentile(a, 99)),
        "max_us": float(np.max(a)),
        "n": int(a.size),
    }


def machine() -> dict:
    try:
        cpu = next(
            ln.split(":", 1)[1].strip()
            for ln in open("/proc/cpuinfo")
            if ln.startswith("model name")
        )
    except Exception:  # noqa: BLE001
        cpu = platform.processor()
    import scipy

    return {
        "date": datetime.datetime.now(datetime.timezone.utc).strftime("%Y-%m-%d %H:%M UTC"),
        "cpu": cpu,
        "cores": os.cpu_count(),
        "python": platform.python_version(),
        "numpy": np.__version__,
        "scipy": scipy.__version__,
        "git": subprocess.run(
            ["git", "rev-parse", "--short", "HEAD"], cwd=ROOT, capture_output=True, text=True
        ).stdout.strip(),
    }


def save(name: str, data: dict) -> Path:
    RESULTS.mkdir(parents=True, exist_ok=True)
    p = RESULTS / f"{name}.json"
    data = {"machine": machine(), **data}
    p.write_text(json.dumps(data, indent=2) + "\n")
    return p


def timed(fn, n: int):
    out = np.empty(n)
    pc = time.perf_counter
    for i in range(n):
        t0 = pc()
        fn()
        out[i] = pc() - t0
    return out
