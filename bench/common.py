"""Shared helpers of the benchmarks: the shipped configs, timing statistics, machine info."""

from __future__ import annotations

import datetime
import json
import math
import os
import platform
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

import numpy as np  # noqa: E402

from flexlink_control.sim.loader import Setup, controller_params, plant_params  # noqa: E402

RESULTS = ROOT / "bench" / "results"


def node_cmd(module: str, params: str, *overrides: str, script=None) -> list[str]:
    """The command line of a node with a shipped parameters file and ``name:=value`` overrides;
    ``script`` (a sequence: a script's path, then its own arguments) run in place of ``python -m
    module``."""
    run = ["-m", module] if script is None else [str(p) for p in script]
    cmd = [sys.executable, *run, "--ros-args", "--params-file", str(ROOT / "config" / params)]
    for o in overrides:
        cmd += ["-p", o]
    return cmd


def fo_smc_cmd(*overrides: str, script=None) -> list[str]:
    return node_cmd("flexlink_control.nodes.fo_smc", "fo_smc.yaml", *overrides, script=script)


def plant_cmd(*overrides: str) -> list[str]:
    return node_cmd("flexlink_sim.node", "plant_sim.yaml", *overrides)


def ros_env(domain: int | None = None) -> dict:
    """The environment of a benchmark's nodes: their own ROS domain, localhost discovery, this
    checkout on the path."""
    return dict(
        os.environ,
        ROS_DOMAIN_ID=str(domain or (1 + os.getpid() % 101)),
        ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST",
        PYTHONPATH=str(ROOT),
    )


def configs():
    return controller_params(ROOT / "config/fo_smc.yaml"), plant_params(
        ROOT / "config/plant_sim.yaml"
    )


def shipped(mode="regulation"):
    s = Setup.from_files(
        ROOT / "config/fo_smc.yaml", ROOT / "config/plant_sim.yaml", scenario=mode
    )
    return s.design, s.controller, s.plant, s.reference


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
        "git": _revision(),
        # the machine's speed this session (it has differed 4x between sessions): the shipped
        # FO-SMC step's median, as bench_step.py measures it (docs/performance.md: 2.54 us)
        "fosmc_step_us": round(step_speed_us(), 2),
    }


_NOT_CODE = (":!bench/results", ":!docs")  # (a run's own results make the tree differ)


def _revision() -> str:
    """The commit measured, with ``-dirty`` when its tracked files other than the results and
    the docs differ from it."""

    def git(*a: str) -> str:
        return subprocess.run(["git", *a], cwd=ROOT, capture_output=True, text=True).stdout

    rev = git("rev-parse", "--short", "HEAD").strip()
    changed = git("status", "--porcelain", "--untracked-files=no", "--", ".", *_NOT_CODE)
    return rev + ("-dirty" if changed.strip() else "")


def step_speed_us(n: int = 5000) -> float:
    """The median microseconds of the shipped FO-SMC step on a regulation run's measurements."""
    _, ctrl, ys = regulation_run(n)
    return float(np.median(step_times(ctrl, ys)) * 1e6)


def regulation_run(n: int):
    """(design, law, measurements): the shipped regulation run's first ``n`` measurements, the
    law reset after it (to be timed on them: :func:`step_times`)."""
    d, ctrl, plant, _ = shipped()
    ys = []
    for _ in range(n):
        y = plant.measure()
        ys.append(y)
        plant.step(ctrl.step(*y, math.pi / 4).u_applied)
    ctrl.reset()
    return d, ctrl, ys


def step_times(law, ys) -> np.ndarray:
    """Seconds of each ``law.step`` on the measurements ``ys`` (the regulation's target)."""
    it = iter(ys)
    step, th = law.step, math.pi / 4
    return timed(lambda: step(*next(it), th), len(ys))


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
