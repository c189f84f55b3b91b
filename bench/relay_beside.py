#!/usr/bin/env python3
"""Starvation check: a normal-priority relay beside the running loop.

plant_sim (realtime, 1 kHz) and fo_smc run as the demo runs them (SCHED_FIFO where allowed);
beside them a plain rclpy node at normal priority relays /joint_states to /relayed (a user's
driver bridge). Counts what the relay received against what plant_sim published, and how long
fo_smc takes to stop on SIGINT. Target (issue 34): the relay keeps at least 99 % of the
messages. Results in bench/results/relay_beside.json.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from common import ROOT, fo_smc_cmd, plant_cmd, ros_env, save

RELAY = """
import sys, time, rclpy
from sensor_msgs.msg import JointState
from rclpy.qos import QoSProfile, ReliabilityPolicy
rclpy.init()
n = rclpy.create_node("relay")
q = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE)
pub = n.create_publisher(JointState, "/relayed", q)
count = [0]
def cb(m):
    count[0] += 1
    pub.publish(m)
n.create_subscription(JointState, "/joint_states", cb, q)
try:
    while rclpy.ok():
        rclpy.spin_once(n, timeout_sec=0.05)
except BaseException:
    pass
print("RELAYED", count[0], flush=True)
"""


def main():
    duration = float(sys.argv[1]) if len(sys.argv) > 1 else 6.0
    tmp = Path(tempfile.mkdtemp())
    env = ros_env()
    stats = tmp / "stats.json"
    ctrl = subprocess.Popen(
        fo_smc_cmd(), env=env, stdout=open(tmp / "ctrl.log", "w"), stderr=subprocess.STDOUT
    )
    relay = subprocess.Popen(
        [sys.executable, "-c", RELAY], env=env, stdout=subprocess.PIPE, text=True
    )
    time.sleep(3.0)
    plant = subprocess.run(
        plant_cmd(
            f"duration:={duration}",
            f"stats_file:={stats}",
            "min_subscribers:=2",
            "wait_for_controller:=30.0",
        ),
        env=env,
        capture_output=True,
        text=True,
    )
    time.sleep(0.5)
    t0 = time.monotonic()
    ctrl.send_signal(signal.SIGINT)
    ctrl.wait(20)
    stop_s = time.monotonic() - t0
    relay.send_signal(signal.SIGINT)
    out, _ = relay.communicate(timeout=20)
    got = int(next(ln for ln in out.splitlines() if ln.startswith("RELAYED")).split()[1])
    st = json.loads(stats.read_text())
    res = {
        "duration_s": duration,
        "published": st["measurements"],
        "relayed": got,
        "kept_fraction": got / st["measurements"],
        "late_fraction": st["late_fraction"],
        "fo_smc_stop_s": stop_s,
        "root": os.geteuid() == 0,
        "plant_rc": plant.returncode,
    }
    save("relay_beside", res)
    print(
        f"relay kept {got} of {st['measurements']} ({100 * res['kept_fraction']:.2f} %; target "
        f">= 99 %); plant late {100 * st['late_fraction']:.2f} %; fo_smc stopped {stop_s:.2f} s "
        "after SIGINT",
        flush=True,
    )


if __name__ == "__main__":
    sys.path.insert(0, str(ROOT))
    main()
