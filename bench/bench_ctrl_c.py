#!/usr/bin/env python3
"""Ctrl-C mid-move on an arm with a tip mass, through the nodes on the wall clock (issue 42).

plant_sim (realtime, 1 kHz) with ``config/payload_arm/plant_sim.yaml`` (a 0.1 kg tip mass,
first mode 1.0 Hz) and ``--coulomb`` N m of hub Coulomb friction (0.005, the issue's case), its
samples remapped to /plant/joint_states and forwarded by ``test/relay_driver.py`` (the driver a
real arm has); fo_smc with ``config/payload_arm/fo_smc.yaml`` and ``measurement.source_node``
the relay. SIGINT goes to fo_smc ``--at`` s after plant_sim starts (mid-move).

Judged from plant_sim's ground truth (its trajectory file: hub, tip, torque at 1 kHz) from the
moment fo_smc says ``SIGINT: at rest ...`` (the log line's stamp against plant_sim's start line):
hub and tip rates below 0.01 rad/s and the tip's range below 0.5 mrad (an encoder's step) from
then to the end of the run (issue 42's target: at rest, no ringing above the encoder step,
before "at rest" is said). Also: the time from the signal to the line, the tip's travel after
the signal, the last torque plant_sim held, a traceback anywhere.

Results in bench/results/ctrl_c.json; docs/safety.md quotes them.

    python bench/bench_ctrl_c.py [--runs 10] [--at 0.5 0.8 1.1] [--coulomb 0.005]

``BENCH_PREFIX="taskset -c 0"`` runs every process on one core.
"""

from __future__ import annotations

import argparse
import os
import re
import signal
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from common import ROOT, save

sys.path.insert(0, str(ROOT / "test"))

from rosutil import Proc, new_domain_id, node_cmd, ros_env  # noqa: E402

PREFIX = os.environ.get("BENCH_PREFIX", "").split()
CONFIG = ROOT / "config"
RELAY = ROOT / "test" / "relay_driver.py"
STAMP = re.compile(r"^\[(\w+)\] \[(\d+\.\d+)\] \[(\w+)\]: (.*)$")
RATE_LIMIT = 0.01  # rad/s
RANGE_LIMIT = 5e-4  # rad


def _stamp(log: str, node: str, text: str) -> float | None:
    for ln in log.splitlines():
        m = STAMP.match(ln)
        if m and m.group(3) == node and text in m.group(4):
            return float(m.group(2))
    return None


def one_run(tmp: Path, at: float, coulomb: float, duration: float, stall=None) -> dict:
    tmp.mkdir(parents=True, exist_ok=True)
    env = ros_env(new_domain_id())
    traj = tmp / "traj.npz"
    ctrl = Proc(
        PREFIX
        + node_cmd(
            "flexlink_control.nodes.fo_smc",
            CONFIG / "payload_arm" / "fo_smc.yaml",
            overrides={"measurement.source_node": "relay_driver"},
        ),
        env,
        tmp / "c.log",
    )
    relay_args = [] if stall is None else ["--stall", str(at + stall[0]), str(stall[1])]
    relay = Proc(PREFIX + [sys.executable, str(RELAY), *relay_args], env, tmp / "r.log")
    plant = Proc(
        PREFIX
        + node_cmd(
            "flexlink_sim.node",
            CONFIG / "plant_sim.yaml",
            CONFIG / "payload_arm" / "plant_sim.yaml",
            overrides={
                "duration": duration,
                "trajectory_file": traj,
                "wait_for_controller": 60.0,
                "friction.coulomb": coulomb,
            },
            remaps={"/joint_states": "/plant/joint_states"},
        ),
        env,
        tmp / "p.log",
    )
    try:
        t_end = time.monotonic() + 90
        while "running realtime" not in plant.output() and time.monotonic() < t_end:
            time.sleep(0.005)
        time.sleep(at)
        t_sig = time.time()
        ctrl.p.send_signal(signal.SIGINT)
        rc_ctrl = ctrl.wait(30)
        plant.wait(duration + 60)
    finally:
        for p in (ctrl, relay, plant):
            p.stop()
    c_log, p_log = ctrl.output(), plant.output()
    t0 = _stamp(p_log, "plant_sim", "running realtime")
    t_rest = _stamp(c_log, "fo_smc", "SIGINT: at rest")
    tj = np.load(traj)
    hub, tip, torque = tj["hub_true"], tj["tip_true"], tj["torque"]
    n = tip.size
    row = {
        "at_s": at,
        "rc_fo_smc": rc_ctrl,
        "traceback": "Traceback" in c_log + p_log + relay.output(),
        "said_at_rest": t_rest is not None,
        "last_torque": float(torque[np.isfinite(torque)][-1]),
        "not_at_rest_said": "not at rest" in c_log,
    }
    if t0 is None or t_rest is None:
        said = [ln for ln in c_log.splitlines() if "SIGINT" in ln or "stop" in ln]
        return row | {"ok": False, "fo_smc_said": said[-4:]}
    k_sig = int(round((t_sig - t0) * 1000))
    k_rest = int(round((t_rest - t0) * 1000))
    if not 0 <= k_sig < k_rest < n - 100:
        return row | {"ok": False, "k_sig": k_sig, "k_rest": k_rest, "samples": n}
    w_hub = np.abs(np.diff(hub[k_rest:])) * 1000.0
    w_tip = np.abs(np.diff(tip[k_rest:])) * 1000.0
    rng = float(np.ptp(tip[k_rest:]))
    row |= {
        "signal_to_rest_said_s": round((k_rest - k_sig) / 1000.0, 3),
        "tip_moved_after_signal_rad": round(float(tip[k_rest] - tip[k_sig]), 4),
        "hub_rate_max_after": float(np.max(w_hub)),
        "tip_rate_max_after": float(np.max(w_tip)),
        "tip_range_after_mrad": round(rng * 1e3, 4),
        "seconds_judged": round((n - k_rest) / 1000.0, 3),
    }
    row["ok"] = bool(
        not row["traceback"]
        and row["hub_rate_max_after"] < RATE_LIMIT
        and row["tip_rate_max_after"] < RATE_LIMIT
        and rng < RANGE_LIMIT
        and row["last_torque"] == 0.0
    )
    return row


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=10, help="runs per signal time")
    ap.add_argument("--at", type=float, nargs="+", default=[0.5], help="signal times [s]")
    ap.add_argument("--coulomb", type=float, default=0.005, help="hub Coulomb friction [N m]")
    ap.add_argument("--duration", type=float, default=9.0, help="plant_sim's run [s]")
    ap.add_argument(
        "--stall",
        type=float,
        nargs=2,
        metavar=("AFTER", "FOR"),
        help="the relay stalls FOR s, AFTER s after the signal (while braking)",
    )
    a = ap.parse_args()
    if a.runs < 1 or a.coulomb < 0 or any(t <= 0 for t in a.at) or a.duration <= max(a.at) + 4:
        print(
            "error: --runs >= 1, --coulomb >= 0, --at > 0 and --duration > --at + 4 s",
            file=sys.stderr,
        )
        return 2
    rows = []
    t_start = time.monotonic()
    with tempfile.TemporaryDirectory() as d:
        for at in a.at:
            for k in range(a.runs):
                r = one_run(Path(d) / f"{at}_{k}", at, a.coulomb, a.duration, a.stall)
                rows.append(r)
                print(
                    f"[{time.monotonic() - t_start:5.0f} s] SIGINT at {at} s, run {k + 1}: "
                    f"{'ok ' if r['ok'] else 'MISS'} "
                    + ", ".join(
                        f"{key} {r.get(key)}"
                        for key in (
                            "signal_to_rest_said_s",
                            "hub_rate_max_after",
                            "tip_rate_max_after",
                            "tip_range_after_mrad",
                            "tip_moved_after_signal_rad",
                        )
                    ),
                    flush=True,
                )
    summary = {
        str(at): {
            "runs": sum(r["at_s"] == at for r in rows),
            "ok": sum(r["ok"] for r in rows if r["at_s"] == at),
        }
        for at in a.at
    }
    print(summary)
    save(
        "ctrl_c" + ("_stall" if a.stall else "") + ("_onecore" if PREFIX else ""),
        {
            "coulomb": a.coulomb,
            "prefix": PREFIX,
            "stall": a.stall,
            "summary": summary,
            "runs": rows,
        },
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
