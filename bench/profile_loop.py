#!/usr/bin/env python3
"""Where fo_smc's loop spends a sample, live: fo_smc (shipped files) against plant_sim at 1 kHz,
with the functions of its measurement path, its guarded law and its executor wrapped by a timer
(wall time per call, perf_counter_ns: the loop thread runs at SCHED_FIFO, so its wall time is its
CPU time but for preemption by the kernel). Each wrapper adds about 0.3 us to its caller.

A sampling profiler is no help here: py-spy 0.4.4 counts a thread waiting in the middleware's C
wait as running (55 % of the loop thread's samples were the wait and the take in one 10 s run),
and its 1 kHz sampling disturbs the loop it measures.

``python bench/profile_loop.py [--stub-law] [--duration S]``: the table, and
bench/results/profile_loop.json. ``--stub-law``: with the guarded law replaced by the stub of
bench/fo_smc_stub_law.py.
"""

from __future__ import annotations

import argparse
import collections
import json
import sys
import tempfile
import time
from pathlib import Path

WRAPPED = {
    "flexlink_control.nodes.measurements:MeasurementPath": [
        "_on_batch",
        "_on_measurement",
        "_stepped",
        "_publish_signals",
        "_record_hold",
        "_reference_at",
        "_positions",
        "_watch_step",
        "_check_listeners",
    ],
    "flexlink_control.nodes.fo_smc:FoSmcNode": ["_command"],
    "flexlink_control.core.guards.safety:SafeLoop": [
        "on_measurement",
        "_gate",
        "_limits_or_monitor",
        "_step",
        "feed_monitor",
    ],
    "flexlink_control.core.guards.monitor:ConsistencyMonitor": ["feed", "check", "freeze_check"],
    "flexlink_control.core.laws.controller:FOSMC": ["step"],
    "rclpy.executors:SingleThreadedExecutor": ["spin_once"],
    "flexlink_control.nodes.graphwatch:GraphWatch": ["poll_if_changed", "poll"],
}


def _wrap_all(acc: dict) -> None:
    import importlib

    pc = time.perf_counter_ns

    def wrap(cls, name):
        f = getattr(cls, name)
        key = f"{cls.__name__}.{name}"

        def timed(*a, **k):
            t = pc()
            try:
                return f(*a, **k)
            finally:
                d = acc[key]
                d[0] += pc() - t
                d[1] += 1

        setattr(cls, name, timed)

    for where, names in WRAPPED.items():
        mod, cls = where.split(":")
        c = getattr(importlib.import_module(mod), cls)
        for n in names:
            wrap(c, n)


def node_main(out: str, stub: bool) -> int:
    """In fo_smc's process: wrap, run fo_smc, write the sums at its end."""
    import atexit

    acc = collections.defaultdict(lambda: [0, 0])
    if stub:
        import fo_smc_stub_law  # noqa: F401 - replaces the guarded law on import
    _wrap_all(acc)

    @atexit.register
    def dump():
        Path(out).write_text(json.dumps({k: {"ns": v[0], "calls": v[1]} for k, v in acc.items()}))

    from flexlink_control.nodes import fo_smc

    sys.argv = [sys.argv[0], *sys.argv[sys.argv.index("--ros-args") :]]
    return fo_smc.main()


def main() -> None:
    if "--node" in sys.argv:
        i = sys.argv.index("--node")
        sys.exit(node_main(sys.argv[i + 1], "--stub" in sys.argv[: sys.argv.index("--ros-args")]))
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--stub-law", action="store_true")
    ap.add_argument("--window", type=float, default=8.0)
    a = ap.parse_args()
    from loopcpu import measure

    from common import ROOT, fo_smc_cmd, plant_cmd, ros_env, save

    tmp = Path(tempfile.mkdtemp())
    sums = tmp / "sums.json"
    me = [Path(__file__).resolve(), "--node", sums] + (["--stub"] if a.stub_law else [])
    cmd = fo_smc_cmd(script=me)
    st = tmp / "stats.json"
    dur = a.window + 3.0
    r = measure(
        cmd,
        plant_cmd(f"duration:={dur}", f"stats_file:={st}", "wait_for_controller:=60.0"),
        dict(ros_env(), PYTHONPATH=f"{ROOT}:{ROOT / 'bench'}"),
        window=a.window,
        stats_file=st,
        cwd=ROOT,
    )
    got = json.loads(sums.read_text())
    samples = max(v["calls"] for k, v in got.items() if k.endswith("_on_measurement"))
    spins = got.pop("SingleThreadedExecutor.spin_once", {"calls": 0})["calls"]
    rows = sorted(
        (
            (k, v["ns"] / max(v["calls"], 1) / 1e3, v["calls"], v["ns"] / samples / 1e3)
            for k, v in got.items()
            if v["calls"]
        ),
        key=lambda x: -x[3],
    )
    th = r.get("threads", {}).get("answer", {})
    print(
        f"fo_smc CPU {100 * r.get('answer_cpu', 0):.1f} % of a core ("
        + ", ".join(f"{k} {100 * v:.1f}" for k, v in sorted(th.items()) if v > 0.002)
        + f"), {samples} samples; the executor spun {spins} times (the main thread)"
    )
    print(f"{'function':42s} {'us a call':>10s} {'calls':>8s} {'us a sample':>12s}")
    for k, per, n, per_sample in rows:
        print(f"{k:42s} {per:10.2f} {n:8d} {per_sample:12.2f}")
    save(
        "profile_loop_stub" if a.stub_law else "profile_loop",
        {
            "window_s": a.window,
            "answer_cpu": r.get("answer_cpu"),
            "threads": th,
            "samples": samples,
            "executor_spins": spins,
            "functions": {
                k: {"us_per_call": p, "calls": n, "us_per_sample": s} for k, p, n, s in rows
            },
        },
    )


if __name__ == "__main__":
    main()
