#!/usr/bin/env python3
"""The floor: a minimal rclpy node answering every JointState with a Float64MultiArray."""

import sys

import rclpy
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

sys.path.insert(0, __file__.rsplit("/", 2)[0])
from flexlink_control.nodes.common import LOOP_QOS, make_executor  # noqa: E402


def main():
    rclpy.init()
    node = rclpy.create_node("echo")
    kind = sys.argv[1] if len(sys.argv) > 1 else "events"
    pub = node.create_publisher(Float64MultiArray, "/effort_controller/commands", LOOP_QOS)
    msg = Float64MultiArray()
    msg.data = [0.0]
    import gc

    if "--gc-freeze" in sys.argv:
        gc.collect()
        gc.freeze()
        gc.disable()
    node.create_subscription(JointState, "/joint_states", lambda m: pub.publish(msg), LOOP_QOS)
    ex = make_executor(kind)
    ex.add_node(node)
    try:
        while rclpy.ok():
            ex.spin_once(timeout_sec=0.05)
    except Exception:  # noqa: BLE001 - ExternalShutdownException on SIGINT
        pass
    finally:
        if rclpy.ok():
            rclpy.shutdown()


if __name__ == "__main__":
    main()
