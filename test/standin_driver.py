#!/usr/bin/env python3
"""A stand-in for a ros2_control hardware stack, for the hardware-swap test.

Like joint_state_broadcaster + JointGroupEffortController named effort_controller:
publishes /joint_states with its own joint names (an extra joint first, the
tip encoder, then the arm joint) at --rate Hz, takes /effort_controller/commands
as one value per controlled joint [gripper_joint, arm_joint], drops wrong-size
commands, holds the last command.  The physics is the package's plant core.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

import rclpy  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402
from std_msgs.msg import Float64MultiArray  # noqa: E402

from flexlink_control.core.model import (
    modal_from_table,  # noqa: E402
    paper,
)
from flexlink_control.nodes.common import LOOP_QOS, make_executor  # noqa: E402
from flexlink_control.sim.plant import Plant  # noqa: E402


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--rate", type=float, default=500.0)
    ap.add_argument("--duration", type=float, default=4.0)
    ap.add_argument("--stats", required=True)
    a = ap.parse_args()
    rclpy.init()
    node = rclpy.create_node("standin_driver")
    md = modal_from_table(**paper.TABLE1, J=0.002 + 0.5 / 3, length=1.0, zeta=0.05)
    plant = Plant(md, 1.0 / a.rate)
    state = {"u": 0.0, "commands": 0, "bad": 0, "grip": 0.0}

    def on_cmd(msg):
        if len(msg.data) != 2:
            state["bad"] += 1
            return
        state["grip"] = max(state["grip"], abs(msg.data[0]))
        state["u"] = msg.data[1]
        state["commands"] += 1

    sub = node.create_subscription(
        Float64MultiArray, "/effort_controller/commands", on_cmd, LOOP_QOS
    )
    pub = node.create_publisher(JointState, "/joint_states", LOOP_QOS)
    ex = make_executor("events")
    ex.add_node(node)
    t_end = time.monotonic() + 60
    while node.count_publishers(sub.topic_name) < 1 or pub.get_subscription_count() < 1:
        ex.spin_once(timeout_sec=0.05)
        if time.monotonic() > t_end:
            return 2
    t_end = time.monotonic() + 0.3
    while time.monotonic() < t_end:
        ex.spin_once(timeout_sec=0.05)
    js = JointState()
    js.name = ["gripper_joint", "arm_tip_encoder", "arm_joint"]
    n = int(a.duration * a.rate)
    dt = 1.0 / a.rate
    t_next = time.perf_counter()
    for _ in range(n + 1):
        yc, yt = plant.measure()
        js.header.stamp = node.get_clock().now().to_msg()
        js.position = [0.0, yt, yc]
        pub.publish(js)
        t_next += dt
        while (rem := t_next - time.perf_counter()) > 0:
            ex.spin_once(timeout_sec=rem)
        plant.step(state["u"])
    tr = plant.truth()
    Path(a.stats).write_text(
        json.dumps(
            {
                "measurements": n + 1,
                "commands": state["commands"],
                "bad_commands": state["bad"],
                "final_tip": tr.theta_t,
                "max_gripper_command": state["grip"],
            }
        )
    )
    node.destroy_node()
    rclpy.shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main())
