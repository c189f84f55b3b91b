#!/usr/bin/env python3
"""fo_smc's own cost above the floor, in one run: CPU per sample (per process and per thread)
and the latency from measurement to command, fo_smc against a bare rclpy echo node answering the
same plant_sim (the echo's wait-set loop is fo_smc's loop without the law and its guards; the
EventsExecutor echo beside it). Interleaved repeats. ``--one-core``: every process under
``taskset -c 0``. ``--against REV``: fo_smc of git revision REV too (a worktree in a temporary
folder), in the same rounds, to measure a change. ``--stub-law``: fo_smc with its guarded law
replaced by a stub of no cost too (bench/fo_smc_stub_law.py): the most a compiled law and guards
could take off.

Targets (issue 46): fo_smc's CPU at most 1.3x the echo's, latency p99 at most 1.2x, p50 at
most 1.15x. Results in bench/results/loop_floor.json (``--one-core``: loop_floor_onecore.json)
and docs/performance.md.
"""

from __future__ import annotations

import argparse
import shutil
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

from loopcpu import measure

from common import ROOT, fo_smc_cmd, plant_cmd, ros_env, save

PY = sys.executable
STUB = "fo_smc, law stubbed"


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--window", type=float, default=8.0)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--one-core", action="store_true")
    ap.add_argument("--against", metavar="REV", help="fo_smc of this git revision too")
    ap.add_argument("--stub-law", action="store_true", help="fo_smc with a stub law too")
    a = ap.parse_args()
    other = None
    if a.against:
        other = Path(tempfile.mkdtemp()) / "tree"
        subprocess.run(
            ["git", "worktree", "add", "--detach", str(other), a.against], cwd=ROOT, check=True
        )
    try:
        run(a, other)
    finally:
        if other is not None:
            subprocess.run(["git", "worktree", "remove", "--force", str(other)], cwd=ROOT)
            shutil.rmtree(other.parent, ignore_errors=True)


def run(a, other: Path | None) -> None:
    prefix = ["taskset", "-c", "0"] if a.one_core else []
    dur = a.window + 3.0
    configs = [
        ("echo (wait set)", [PY, str(ROOT / "bench" / "echo_waitset.py")]),
        ("echo (EventsExecutor)", [PY, str(ROOT / "bench" / "echo_node.py"), "events"]),
        ("fo_smc", fo_smc_cmd()),
    ]
    if a.stub_law:
        configs.append((STUB, fo_smc_cmd(script=[ROOT / "bench" / "fo_smc_stub_law.py"])))
    env = {name: ros_env() for name, _ in configs}
    if other is not None:  # its own tree on the path, its own shipped files
        name = f"fo_smc at {a.against}"
        cfg = str(ROOT / "config")
        cmd = [c.replace(cfg, str(other / "config"), 1) for c in fo_smc_cmd()]
        configs.append((name, cmd))
        env[name] = dict(ros_env(), PYTHONPATH=str(other))
    cwd = {name: other if name.startswith("fo_smc at") else ROOT for name, _ in configs}
    runs = []
    for rep in range(a.repeat):
        for name, ans in configs:
            st = Path(tempfile.mkdtemp()) / "stats.json"
            pc = plant_cmd(f"duration:={dur}", f"stats_file:={st}", "wait_for_controller:=60.0")
            r = measure(
                prefix + ans,
                prefix + pc,
                env[name],
                window=a.window,
                stats_file=st,
                cwd=cwd[name],  # (python -m finds the package in its working folder first)
            )
            r.pop("plant_log", None)
            r["name"], r["repeat"] = name, rep
            ps = r.get("plant_stats", {})
            th = r.get("threads", {}).get("answer", {})
            print(
                f"{name:22s} CPU {100 * r.get('answer_cpu', 0):5.1f} % ("
                + ", ".join(f"{k} {100 * v:.1f}" for k, v in sorted(th.items()) if v > 0.002)
                + f")  latency p50 {ps.get('latency_p50_us', 0):.0f} p99 "
                f"{ps.get('latency_p99_us', 0):.0f} us  late "
                f"{100 * ps.get('late_fraction', 0):.2f} %",
                flush=True,
            )
            runs.append(r)

    def med(name, get):
        v = [get(r) for r in runs if r["name"] == name and r.get("ok") and r.get("plant_stats")]
        return statistics.median(v) if v else float("nan")

    summary = {}
    for name, _ in configs:
        summary[name] = {
            "cpu": med(name, lambda r: r["answer_cpu"]),
            "p50_us": med(name, lambda r: r["plant_stats"]["latency_p50_us"]),
            "p99_us": med(name, lambda r: r["plant_stats"]["latency_p99_us"]),
        }
    # each repeat's ratio (the runs next to each other: the machine's speed drifts between
    # repeats, by 1.5x in one session here), then their median
    get = {
        "cpu": lambda r: r["answer_cpu"],
        "p50_us": lambda r: r["plant_stats"]["latency_p50_us"],
        "p99_us": lambda r: r["plant_stats"]["latency_p99_us"],
    }
    by = {(r["name"], r["repeat"]): r for r in runs if r.get("ok") and r.get("plant_stats")}

    def per(top: str, bottom: str) -> dict:
        """Each metric's ratios top / bottom, repeat by repeat."""
        return {
            k: [
                f(by[top, i]) / f(by[bottom, i])
                for i in range(a.repeat)
                if (top, i) in by and (bottom, i) in by
            ]
            for k, f in get.items()
        }

    def medians(v: dict) -> dict:
        return {k: statistics.median(x) if x else float("nan") for k, x in v.items()}

    per_repeat = per("fo_smc", "echo (wait set)")
    ratios = medians(per_repeat)
    stubbed = {}
    if a.stub_law:  # what is left without the guarded law's Python, against the echo
        stubbed = medians(per(STUB, "echo (wait set)"))
        print(
            f"{STUB} against the wait-set echo: CPU {stubbed['cpu']:.2f}x, p50 "
            f"{stubbed['p50_us']:.2f}x, p99 {stubbed['p99_us']:.2f}x"
        )
    against = {}
    if other is not None:  # this tree's fo_smc against REV's, repeat by repeat
        name = f"fo_smc at {a.against}"
        against = medians(per("fo_smc", name))
        print(
            f"fo_smc against {name}: CPU {against['cpu']:.3f}x, p50 {against['p50_us']:.3f}x, "
            f"p99 {against['p99_us']:.3f}x (below 1: this tree's costs less)"
        )
    print(
        f"fo_smc against the wait-set echo (median of the repeats' ratios): CPU "
        f"{ratios['cpu']:.2f}x (target 1.3x), latency p50 {ratios['p50_us']:.2f}x (1.15x), "
        f"p99 {ratios['p99_us']:.2f}x (1.2x)"
    )
    save(
        ("loop_floor_onecore" if a.one_core else "loop_floor")
        + ("_against" if other is not None else ""),
        {
            "window_s": a.window,
            "prefix": " ".join(prefix),
            "runs": runs,
            "summary": summary,
            "ratios": ratios,
            "ratios_per_repeat": per_repeat,
            "against": {"rev": a.against, "ratios": against} if other is not None else None,
            "stubbed_law": stubbed or None,
            "targets": {"cpu": 1.3, "p50_us": 1.15, "p99_us": 1.2},
        },
    )


if __name__ == "__main__":
    main()
