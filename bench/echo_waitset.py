#!/usr/bin/env python3
"""The floor with a hand-written wait-set loop instead of an executor (rclpy internals)."""

import sys

import rclpy
from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

sys.path.insert(0, __file__.rsplit("/", 2)[0])
from flexlink_control.nodes.common import LOOP_QOS  # noqa: E402


def main():
    rclpy.init()
    node = rclpy.create_node("echo_waitset")
    pub = node.create_publisher(Float64MultiArray, "/effort_controller/commands", LOOP_QOS)
    msg = Float64MultiArray()
    msg.data = [0.0]
    sub = node.create_subscription(JointState, "/joint_states", lambda m: None, LOOP_QOS)
    ctx = node.context
    with ctx.handle:
        ws = _rclpy.WaitSet(1, 0, 0, 0, 0, 0, ctx.handle)
    h = sub.handle
    try:
        while rclpy.ok():
            ws.clear_entities()
            with h:
                ws.add_subscription(h)
                ws.wait(50_000_000)
                if ws.is_ready("subscription", 0):
                    while h.take_message(JointState, False) is not None:
                        pub.publish(msg)
    except Exception:  # noqa: BLE001 - shutdown by signal
        pass
    finally:
        if rclpy.ok():
            rclpy.shutdown()


if __name__ == "__main__":
    main()
