#!/usr/bin/env python3
"""The plant's floor: a bare 1 kHz publisher of JointState that takes one command per tick.

No physics, no statistics: what rclpy costs a process that publishes a measurement every period
and takes the answer. ``bench_ros_loop.py`` compares plant_sim's CPU per sample with this one's,
in the same run. Usage: ``bare_plant.py DURATION_S``.
"""

import sys
import time

import rclpy
from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

sys.path.insert(0, __file__.rsplit("/", 2)[0])
from flexlink_control.nodes.common import LOOP_QOS  # noqa: E402


def main():
    duration = float(sys.argv[1]) if len(sys.argv) > 1 else 10.0
    rclpy.init()
    node = rclpy.create_node("bare_plant")
    pub = node.create_publisher(JointState, "/joint_states", LOOP_QOS)
    sub = node.create_subscription(
        Float64MultiArray, "/effort_controller/commands", lambda m: None, LOOP_QOS
    )
    msg = JointState()
    msg.name = ["hub", "tip"]
    deadline = time.monotonic() + 30
    while pub.get_subscription_count() < 1 and time.monotonic() < deadline:
        time.sleep(0.05)
    time.sleep(0.3)
    print("running", flush=True)
    with node.context.handle:
        ws = _rclpy.WaitSet(1, 0, 0, 0, 0, 0, node.context.handle)
    h = sub.handle
    dt = 1e-3
    n = int(duration / dt)
    t_next = time.perf_counter()
    try:
        for k in range(n):
            msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(k * 1_000_000, 1_000_000_000)
            msg.position = [0.0, 0.0]
            pub.publish(msg)
            t_next += dt
            while True:
                rem = t_next - time.perf_counter()
                if rem <= 0:
                    break
                ws.clear_entities()
                with h:
                    ws.add_subscription(h)
                    ws.wait(int(rem * 1e9))
                    if ws.is_ready("subscription", 0):
                        h.take_message(Float64MultiArray, False)
    except Exception:  # noqa: BLE001 - shutdown by signal
        pass
    finally:
        if rclpy.ok():
            rclpy.shutdown()


if __name__ == "__main__":
    main()
