#!/usr/bin/env python3
"""Soak and fault run: plant_sim + fo_smc at 1 kHz, realtime, separate processes.

  python bench/soak.py --duration 600            # the 10-minute soak
  python bench/soak.py --duration 60 --fault     # kill plant_sim half-way and restart it

Samples the resident memory of both processes every 2 s, and from the plant's
per-sample record computes, per window, the command latency (p50, p99) and the
late fraction; checks that every measurement was answered (nothing lost).
"""

from __future__ import annotations

import argparse
import json
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent


def rss_kb(pid: int) -> int:
    try:
        for line in open(f"/proc/{pid}/status"):
            if line.startswith("VmRSS:"):
                return int(line.split()[1])
    except OSError:
        pass
    return 0


def soak(
    duration: float,
    *,
    fault: bool = False,
    window: float = 10.0,
    domain: int | None = None,
    quiet=False,
) -> dict:
    tmp = Path(tempfile.mkdtemp())
    from common import fo_smc_cmd, plant_cmd, ros_env  # bench/ is on sys.path (main)

    env = ros_env(domain)

    ctrl = subprocess.Popen(
        fo_smc_cmd(),
        env=env,
        stdout=open(tmp / "ctrl.log", "w"),
        stderr=subprocess.STDOUT,
    )

    def start_plant(tag, dur):
        return subprocess.Popen(
            plant_cmd(
                f"duration:={dur}",
                f"stats_file:={tmp / (tag + '.json')}",
                f"latency_file:={tmp / (tag + '.npz')}",
                "wait_for_controller:=60.0",
            ),
            env=env,
            stdout=open(tmp / f"{tag}.log", "w"),
            stderr=subprocess.STDOUT,
        )

    mem = []
    phases = []
    try:
        first = duration / 2 if fault else duration
        plant = start_plant(
            "plant1", first if not fault else duration
        )  # killed half-way when fault
        t0 = time.monotonic()
        t_kill = t0 + first + 5.0 if fault else None
        killed = False
        locked = False
        while True:
            time.sleep(2.0)
            # Memory is sampled from the first lock on: before it the controller is still importing
            # and building its design (its RSS climbs from 160 to 520 MiB then), which is start-up,
            # not growth. A process that has ended reads 0 and is not a sample.
            sample = (time.monotonic() - t0, rss_kb(ctrl.pid), rss_kb(plant.pid))
            if locked or "measurements: locked to" in (tmp / "ctrl.log").read_text():
                locked = True
                if sample[1] and sample[2]:
                    mem.append(sample)
            if fault and not killed and time.monotonic() >= t_kill:
                plant.send_signal(signal.SIGKILL)
                plant.wait()
                killed = True
                time.sleep(1.0)
                phases.append("plant1 killed")
                plant = start_plant("plant2", duration / 2)
                continue
            if plant.poll() is not None:
                if plant.returncode != 0:
                    raise RuntimeError((tmp / "plant1.log").read_text())
                break
            if not quiet and mem and int(mem[-1][0]) % 60 < 2:
                print(
                    f"  soak: {mem[-1][0]:.0f} s, RSS fo_smc {mem[-1][1] / 1024:.1f} MiB, "
                    f"plant_sim {mem[-1][2] / 1024:.1f} MiB",
                    file=sys.stderr,
                    flush=True,
                )
    finally:
        ctrl.send_signal(signal.SIGINT)
        try:
            ctrl.wait(15)
        except subprocess.TimeoutExpired:
            ctrl.kill()
    tag = "plant2" if fault else "plant1"
    st = json.loads((tmp / f"{tag}.json").read_text())
    lat = np.load(tmp / f"{tag}.npz")
    pt, la = lat["publish_time"], lat["latency"]
    per = int(window * 1000)
    windows = []
    for i in range(0, pt.size - per + 1, per):
        lw = la[i : i + per]
        ok = np.isfinite(lw)
        windows.append(
            {
                "t_s": i / 1000.0,
                "p50_us": float(np.median(lw[ok]) * 1e6),
                "p99_us": float(np.percentile(lw[ok], 99) * 1e6),
                "late_fraction": float(np.mean(lw[ok] > 1e-3)),
            }
        )
    mem = np.array(mem)
    ctrl_log = (tmp / "ctrl.log").read_text()
    half = max(1, len(mem) // 4)
    import re

    m = re.search(
        r"stopping after (\d+) control steps, (\d+) measurements rejected, (\d+) watchdog trips",
        ctrl_log,
    )
    steps = int(m.group(1)) if m else -1
    wh = re.search(r"(\d+) stale answers withheld", ctrl_log)
    withheld = int(wh.group(1)) if wh else 0
    pub = re.search(r"published commands=(\d+)", ctrl_log)
    res = {
        "duration_s": duration,
        "controller_steps": steps,
        "controller_commands_published": int(pub.group(1)) if pub else -1,
        # plant -> controller: every measurement became a control step (only meaningful without a
        # fault)
        "measurements_not_stepped": (st["measurements"] - steps) if not fault else None,
        # controller -> plant: every step's command arrived (extra commands are the watchdog's
        # zeros)
        # (an answer withheld after a stall, fo_smc's no-burst rule, is not lost)
        "commands_lost": max(0, steps - withheld - st["commands"]) if not fault else None,
        "withheld_stale_answers": withheld,
        "fault": fault,
        "measurements": st["measurements"],
        "commands": st["commands"],
        "late_commands": st["late_commands"],
        "late_fraction": st["late_fraction"],
        "latency_p50_us": st["latency_p50_us"],
        "latency_p99_us": st["latency_p99_us"],
        "latency_max_us": st["latency_max_us"],
        "rss_ctrl_first_mib": float(np.mean(mem[:half, 1]) / 1024),
        "rss_ctrl_last_mib": float(np.mean(mem[-half:, 1]) / 1024),
        "rss_plant_first_mib": float(np.mean(mem[:half, 2]) / 1024) if not fault else None,
        "rss_plant_last_mib": float(np.mean(mem[-half:, 2]) / 1024),
        "windows": windows,
        "watchdog_trips": ctrl_log.count("watchdog: no valid measurement"),
        "resumed": ctrl_log.count("measurements are back"),
        "final_tip_error": float(
            st["final_state"][0]
            + np.dot([0.3214, -1.6407, 2.4586, -2.3010, 2.1568], st["final_state"][1:6])
            - np.pi / 4
        ),
        "phases": phases,
    }
    return res


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--duration", type=float, default=600.0)
    ap.add_argument("--fault", action="store_true")
    a = ap.parse_args()
    sys.path.insert(0, str(ROOT / "bench"))
    from common import save

    r = soak(a.duration, fault=a.fault)
    save("soak_fault" if a.fault else "soak", r)
    w = r["windows"]
    print(
        f"soak {a.duration:g} s{' with fault' if a.fault else ''}: {r['measurements']} "
        f"measurements, {r['controller_steps']} control steps, {r['commands']} commands received "
        f"(not stepped {r['measurements_not_stepped']}, commands lost {r['commands_lost']}), "
        f"late {100 * r['late_fraction']:.3f} %, latency p50 {r['latency_p50_us']:.0f} p99 "
        f"{r['latency_p99_us']:.0f} us; "
        f"p99 first/last window {w[0]['p99_us']:.0f}/{w[-1]['p99_us']:.0f} us; RSS fo_smc "
        f"{r['rss_ctrl_first_mib']:.1f} -> {r['rss_ctrl_last_mib']:.1f} MiB; "
        f"watchdog trips {r['watchdog_trips']}, resumed {r['resumed']}; final tip error "
        f"{r['final_tip_error'] * 1e3:.3f} mrad"
    )


if __name__ == "__main__":
    main()
