#!/usr/bin/env python3
"""Real time under stress: N runs of the demo's setup per condition, settling counted.

  python bench/bench_stress.py --runs 5                     # every condition, both scenarios
  python bench/bench_stress.py --runs 20 --conditions busy1 --scheduling normal
  python bench/bench_stress.py --runs 10 --scenarios planned   # a planned move (flexlink plan)

Each run starts fo_smc and the recorder (``flexlink record``), then plant_sim in realtime at
1 kHz (the shipped configs, as ``make demo``), and reads the plant's ground truth per sample
(``trajectory_file``). Conditions: ``quiet``; ``busy1`` / ``busy2``: one or two Python busy
loops at normal priority beside the nodes (a compile, RViz); ``sigstop``: fo_smc stopped for
30 ms once a second (SIGSTOP/SIGCONT). Scheduling: ``fifo`` (the nodes' default rt.priority,
SCHED_FIFO where the process may) or ``normal`` (rt.priority 0, what a user without the
privilege gets). A run settles when the true tip stays within 1 mrad of the reference to the
end, with the settling time compared against the offline run of the node's loop (one period
of command delay, the observer fed the reported effort: ``Setup.run(node_loop=True)``).
Results: bench/results/stress.json and a table for docs/performance.md.
"""

from __future__ import annotations

import argparse
import json
import os
import re
import signal
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "bench"))

from flexlink_control.sim.loader import Setup  # noqa: E402
from flexlink_control.sim.simulate import settling_time  # noqa: E402

from common import fo_smc_cmd, plant_cmd, ros_env, save  # noqa: E402

CONDITIONS = ("quiet", "busy1", "busy2", "sigstop")
DURATION = {"regulation": 4.0, "tracking": 6.0, "planned": 4.0}
#: The plan file of the ``planned`` scenario (``flexlink plan`` of the arm, made in main).
PLAN: Path | None = None
BUSY = "while True: pass"


#: An arm's own parameters files over the shipped ones (``--arm DIR``: DIR/fo_smc.yaml and
#: DIR/plant_sim.yaml, as docs/your-arm.md runs them); None: the shipped arm.
ARM: Path | None = None
#: ``flexlink record --nice`` of the runs (0: the recorder at the nodes' own priority)
RECORDER_NICE = 0


def _with_arm(cmd: list[str], name: str) -> list[str]:
    """The node's command line with the arm's file after the shipped one."""
    if ARM is None:
        return cmd
    i = cmd.index("--params-file") + 2
    return cmd[:i] + ["--params-file", str(ARM / name)] + cmd[i:]


def offline(scenario: str) -> tuple[float, object]:
    """The offline settling time of the node's loop and its reference (for the runs)."""
    arm = ARM or ROOT / "config"
    s = Setup.from_files(
        arm / "fo_smc.yaml",
        arm / "plant_sim.yaml",
        scenario=scenario,
        plant_overrides={"delay": 1.0},
        controller_overrides=_plan_params(scenario),
    )
    tr = s.run(DURATION[scenario], node_loop=True)
    return settling_time(tr.t, _error(scenario, tr.t, tr.tip_true, s.reference), 1e-3), s.reference


def _plan_params(scenario: str) -> dict:
    return {"reference.plan_file": str(PLAN)} if scenario == "planned" else {}


def _error(scenario: str, t, tip, reference):
    """The tip's error: from the reference (regulation, tracking), from the target for a planned
    move (its time to the target, not to the plan)."""
    if scenario == "planned":
        return tip - reference.target
    return tip - np.array([reference.full(x)[0] for x in t])


def one_run(scenario: str, condition: str, scheduling: str, reference, domain: int) -> dict:
    tmp = Path(tempfile.mkdtemp())
    env = ros_env(domain)
    rt = ["rt.priority:=0"] if scheduling == "normal" else []
    logs = {n: open(tmp / f"{n}.log", "w") for n in ("ctrl", "rec", "plant")}
    ready = tmp / "ready"
    procs: dict[str, subprocess.Popen] = {}
    hogs: list[subprocess.Popen] = []
    stop_flag = threading.Event()
    stops = [0]
    try:
        procs["ctrl"] = subprocess.Popen(
            _with_arm(
                fo_smc_cmd(
                    f"reference.mode:={scenario}",
                    *[f"{k}:={v}" for k, v in _plan_params(scenario).items()],
                    *rt,
                ),
                "fo_smc.yaml",
            ),
            env=env,
            stdout=logs["ctrl"],
            stderr=subprocess.STDOUT,
        )
        procs["rec"] = subprocess.Popen(
            [sys.executable, "-m", "flexlink_control.cli", "record", "--out", str(tmp / "bag")]
            + ["--until-idle", "2.0", "--ready-file", str(ready), "--wait-publishers"]
            + ["/fo_smc/signals", "/effort_controller/commands"]
            + (["--nice", str(RECORDER_NICE)] if RECORDER_NICE else []),
            env=env,
            stdout=logs["rec"],
            stderr=subprocess.STDOUT,
        )
        t_end = time.monotonic() + 60
        while not ready.exists():
            if time.monotonic() > t_end or any(p.poll() is not None for p in procs.values()):
                raise RuntimeError(f"fo_smc or the recorder did not start: {tmp}")
            time.sleep(0.05)
        n_busy = {"busy1": 1, "busy2": 2}.get(condition, 0)
        hogs = [subprocess.Popen([sys.executable, "-c", BUSY]) for _ in range(n_busy)]
        procs["plant"] = subprocess.Popen(
            _with_arm(
                plant_cmd(
                    f"duration:={DURATION[scenario]}",
                    "min_subscribers:=2",
                    "wait_for_controller:=30.0",
                    f"stats_file:={tmp / 'stats.json'}",
                    f"trajectory_file:={tmp / 'traj.npz'}",
                    *rt,
                ),
                "plant_sim.yaml",
            ),
            env=env,
            stdout=logs["plant"],
            stderr=subprocess.STDOUT,
        )
        if condition == "sigstop":

            def stopper():
                pid = procs["ctrl"].pid
                while not stop_flag.wait(1.0):
                    os.kill(pid, signal.SIGSTOP)
                    time.sleep(0.030)
                    os.kill(pid, signal.SIGCONT)
                    stops[0] += 1

            threading.Thread(target=stopper, daemon=True).start()
        if procs["plant"].wait(DURATION[scenario] * 20 + 60) != 0:
            raise RuntimeError(f"plant_sim failed: {(tmp / 'plant.log').read_text()[-2000:]}")
    finally:
        stop_flag.set()
        for h in hogs:
            h.kill()
            h.wait()
        for name in ("ctrl", "rec", "plant"):
            p = procs.get(name)
            if p is not None and p.poll() is None:
                p.send_signal(signal.SIGCONT)
                p.send_signal(signal.SIGINT)
                try:
                    p.wait(15)
                except subprocess.TimeoutExpired:
                    p.kill()
                    p.wait()
        for f in logs.values():
            f.close()
    st = json.loads((tmp / "stats.json").read_text())
    tj = np.load(tmp / "traj.npz")
    t, tip, tq = tj["t"], tj["tip_true"], tj["torque"]
    ok = np.isfinite(tip)
    t, tip, tq = t[ok], tip[ok], tq[ok]
    err = _error(scenario, t, tip, reference)
    ctrl_log = (tmp / "ctrl.log").read_text()
    wh = re.search(r"(\d+) stale answers withheld in (\d+) stalls", ctrl_log)
    rec = re.search(r"/joint_states: (\d+)", (tmp / "rec.log").read_text())
    return {
        "settling_time": settling_time(t, err, 1e-3),
        "final_error": float(err[-1]),
        "peak_torque": float(np.nanmax(np.abs(tq))),
        "measurements": st["measurements"],
        "commands": st["commands"],
        "late": st["late_commands"],
        "burst_ticks": st["burst_ticks"],
        "max_commands_per_tick": st["max_commands_per_tick"],
        "withheld": int(wh.group(1)) if wh else None,
        "stalls_seen": int(wh.group(2)) if wh else None,
        "sigstops": stops[0],
        "watchdog_trips": ctrl_log.count("watchdog: no valid measurement"),
        "error_lines": ctrl_log.count("[ERROR]"),
        "recorded_measurements": int(rec.group(1)) if rec else None,
    }


def summarise(runs: list[dict], t_off: float) -> dict:
    ts = np.array([r["settling_time"] for r in runs])
    fin = np.isfinite(ts)
    return {
        "runs": len(runs),
        "settled": int(np.sum(fin & (np.abs([r["final_error"] for r in runs]) < 1e-3))),
        "within_offline_plus_0.05s": int(np.sum(ts <= t_off + 0.05)),
        "within_offline_plus_0.3s": int(np.sum(ts <= t_off + 0.3)),
        "settling_min_s": float(np.min(ts)) if len(ts) else None,
        "settling_max_s": float(np.max(ts)) if len(ts) else None,
        "late_fraction_max": max(r["late"] / r["measurements"] for r in runs),
        "lost_max": max(max(0, r["measurements"] - r["commands"]) for r in runs),
        "withheld_max": max((r["withheld"] or 0) for r in runs),
        "burst_ticks_max": max(r["burst_ticks"] for r in runs),
        "peak_torque_max": max(r["peak_torque"] for r in runs),
        "unrecorded_max": max(
            r["measurements"] - (r.get("recorded_measurements") or 0) for r in runs
        ),
    }


def _print_tables(names: list[str]) -> int:
    """The table of saved results (bench/results/NAME.json, in order); a condition run again
    keeps both rows."""
    merged = {"conditions": {}, "offline_settling_s": {}, "root": True}
    for name in names:
        f = ROOT / "bench" / "results" / f"{name}.json"
        if not f.is_file():
            print(f"bench_stress: no results at {f}", file=sys.stderr)
            return 2
        r = json.loads(f.read_text())
        for k, v in r["conditions"].items():
            merged["conditions"][k if k not in merged["conditions"] else f"{k}/{name}"] = v
        merged["offline_settling_s"].update(r["offline_settling_s"])
        merged["root"] = merged["root"] and r["root"]
    print(table(merged))
    return 0


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=5, help="runs per condition (default 5)")
    ap.add_argument("--conditions", nargs="+", choices=CONDITIONS, default=list(CONDITIONS))
    ap.add_argument(
        "--scheduling", nargs="+", choices=("fifo", "normal"), default=["fifo", "normal"]
    )
    ap.add_argument("--scenarios", nargs="+", choices=tuple(DURATION), default=list(DURATION))
    ap.add_argument("--name", default="stress", help="results file bench/results/NAME.json")
    ap.add_argument(
        "--recorder-nice", type=int, default=0, help="flexlink record --nice of every run"
    )
    ap.add_argument(
        "--arm",
        metavar="DIR",
        help="an arm's fo_smc.yaml and plant_sim.yaml over the shipped ones (config/practice_arm)",
    )
    ap.add_argument(
        "--table",
        nargs="+",
        metavar="NAME",
        help="only print the table of saved results (bench/results/NAME.json, in order)",
    )
    a = ap.parse_args()
    if a.table:
        return _print_tables(a.table)
    if a.runs < 1:
        print("bench_stress: --runs must be at least 1", file=sys.stderr)
        return 2
    global ARM, RECORDER_NICE
    RECORDER_NICE = a.recorder_nice
    if a.arm:
        ARM = Path(a.arm).resolve()
        if not all((ARM / f).is_file() for f in ("fo_smc.yaml", "plant_sim.yaml")):
            print(
                f"bench_stress: --arm {a.arm} needs fo_smc.yaml and plant_sim.yaml",
                file=sys.stderr,
            )
            return 2
    results = {"root": os.geteuid() == 0, "arm": str(ARM) if ARM else "shipped", "conditions": {}}
    if "planned" in a.scenarios:
        global PLAN
        from flexlink_control.cli import main as cli_main

        PLAN = Path(tempfile.mkdtemp()) / "plan.json"
        ctrl = (ARM or ROOT / "config") / "fo_smc.yaml"
        if cli_main(["plan", str(ctrl), "--out", str(PLAN), "--quiet", "--no-figures"]) != 0:
            return 1
        results["plan"] = {
            k: v for k, v in json.loads(PLAN.read_text()).items() if k not in ("u", "x", "model")
        }
    total = len(a.scenarios) * len(a.conditions) * len(a.scheduling) * a.runs
    done = 0
    t0 = time.monotonic()
    for sc in a.scenarios:
        t_off, ref = offline(sc)
        results.setdefault("offline_settling_s", {})[sc] = t_off
        for cond in a.conditions:
            for sched in a.scheduling:
                runs = []
                for _ in range(a.runs):
                    runs.append(one_run(sc, cond, sched, ref, 1 + (os.getpid() + done) % 101))
                    done += 1
                    r = runs[-1]
                    print(
                        f"  [{done}/{total}, {time.monotonic() - t0:.0f} s] {sc} {cond} {sched}: "
                        f"settled {r['settling_time']:.3f} s, final {r['final_error'] * 1e3:+.3f} "
                        f"mrad, late {r['late']}, withheld {r['withheld']}, bursts "
                        f"{r['burst_ticks']}",
                        file=sys.stderr,
                        flush=True,
                    )
                key = f"{sc}/{cond}/{sched}"
                results["conditions"][key] = {"summary": summarise(runs, t_off), "runs": runs}
    save(a.name, results)
    print(table(results))
    return 0


def table(results: dict) -> str:
    lines = [
        "| scenario | condition | scheduling | settled (1 mrad) | within offline + 0.05 s | "
        "within + 0.3 s | settling range | late (max) | lost (max) | withheld (max) | "
        "burst ticks (max) | peak torque |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for key, v in results["conditions"].items():
        sc, cond, sched = key.split("/")[:3]
        s = v["summary"]
        n = s["runs"]
        lines.append(
            f"| {sc} | {cond} | {sched} | {s['settled']}/{n} | "
            f"{s['within_offline_plus_0.05s']}/{n} | {s['within_offline_plus_0.3s']}/{n} | "
            f"{s['settling_min_s']:.3f}..{s['settling_max_s']:.3f} s | "
            f"{100 * s['late_fraction_max']:.1f} % | {s['lost_max']} | {s['withheld_max']} | "
            f"{s['burst_ticks_max']} | {s['peak_torque_max']:.3f} N m |"
        )
    off = results["offline_settling_s"]
    lines.append("")
    lines.append(
        "Offline (the node's loop, one period of delay): "
        + ", ".join(f"{k} {v:.3f} s" for k, v in off.items())
        + f"; run as root: {results['root']}."
    )
    return "\n".join(lines)


if __name__ == "__main__":
    sys.exit(main())
