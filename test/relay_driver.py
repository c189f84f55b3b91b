#!/usr/bin/env python3
"""A relaying driver: the process that always sits between a real arm and fo_smc.

It forwards plant_sim's joint states (plant_sim remapped to ``--source``) to ``/joint_states``
as a small Python driver node would, with one fault of its own:

* ``--freeze T``: from T seconds after its first sample on, it repeats the last sample it had
  with the fresh stamps of the samples it still gets (a frozen encoder behind a driver that keeps
  publishing);
* ``--latency L --jitter J``: every sample is held L plus a uniform 0..J seconds before it is
  forwarded (in order);
* ``--drop P``: each sample is dropped with probability P;
* ``--stall AT FOR``: AT seconds after its first sample the driver process stalls for FOR
  seconds (its callback sleeps): plant_sim's samples wait in its queue and go out as a backlog
  when it runs again, as a preempted driver's do;
* ``--priority P``: its forwarding thread at SCHED_FIFO P (default 50, as plant_sim's and
  fo_smc's loop threads; 0: normal scheduling; without the privilege it runs normally).

It forwards from the EventsExecutor's thread, as a small Python driver written for 1 kHz would
(rclpy's SingleThreadedExecutor costs about twice the latency: ../shared/docs/ros-notes.md).

It subscribes to ``--source`` once its own ``/joint_states`` has a subscriber (fo_smc), so
plant_sim, which waits for a subscriber, starts then. The commands go to plant_sim directly,
or with ``--relay-commands`` through this driver too (from ``/effort_controller/commands`` to
``--command-target``, plant_sim's command topic remapped), as a real driver's read and write
share one loop: then a stall stops both ways (a driver relaying the measurements alone applies
fo_smc's commands while its measurements wait, which no driver process does). Writes
``--stats`` (JSON: forwarded, dropped, the monotonic and wall-clock time of the freeze) at the
end.
"""

from __future__ import annotations

import argparse
import json
import random
import sys
import time
from collections import deque
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

import rclpy  # noqa: E402
from rclpy.signals import SignalHandlerOptions  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402
from std_msgs.msg import Float64MultiArray  # noqa: E402

from flexlink_control.nodes.common import LOOP_QOS, MEASUREMENT_QOS, make_executor  # noqa: E402
from flexlink_control.nodes.waitloop import thread_realtime  # noqa: E402


def _stall(a, st: dict, since_first: float) -> None:
    """``--stall``: the process stalls once (the backlog waits in the subscription's queue)."""
    if a.stall and st["stall_wall_ns"] is None and since_first >= a.stall[0]:
        st["stall_wall_ns"] = time.time_ns()
        time.sleep(a.stall[1])


def _wait_for_listener(ex, pub, timeout: float) -> None:
    """Spin until ``pub`` has a subscriber (fo_smc) or ``timeout`` [s] has passed: plant_sim
    starts when the relay's own subscription is there, and the faults' clock with its first
    sample (before, fo_smc once matched 1.5 s after it, and a freeze at 0.6 s was a freeze from
    its first sample)."""
    t_wait = time.monotonic() + timeout
    while pub.get_subscription_count() < 1 and time.monotonic() < t_wait:
        ex.spin_once(timeout_sec=0.01)


def _command_relay(node, a) -> None:
    """``--relay-commands``: fo_smc's commands forwarded to plant_sim from the same executor
    (a stall holds them too)."""
    if a.relay_commands:
        pub = node.create_publisher(Float64MultiArray, a.command_target, LOOP_QOS)
        topic = "/effort_controller/commands"
        node.create_subscription(Float64MultiArray, topic, pub.publish, LOOP_QOS)


def _realtime(priority: int) -> None:
    """The forwarding thread at SCHED_FIFO, as ros2_control's control thread (without the
    privilege: normal scheduling)."""
    try:
        thread_realtime(priority)
    except OSError:
        pass


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--source", default="/plant/joint_states")
    ap.add_argument("--freeze", type=float, default=-1.0)
    ap.add_argument("--latency", type=float, default=0.0)
    ap.add_argument("--jitter", type=float, default=0.0)
    ap.add_argument("--drop", type=float, default=0.0)
    ap.add_argument("--stall", type=float, nargs=2, default=None, metavar=("AT", "FOR"))
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--duration", type=float, default=60.0)
    ap.add_argument("--stats", default="")
    ap.add_argument("--priority", type=int, default=50)
    ap.add_argument("--relay-commands", action="store_true")
    ap.add_argument("--command-target", default="/plant/commands")
    a = ap.parse_args()
    rclpy.init(signal_handler_options=SignalHandlerOptions.NO)
    node = rclpy.create_node("relay_driver")
    pub = node.create_publisher(JointState, "/joint_states", LOOP_QOS)
    _command_relay(node, a)
    rng = random.Random(a.seed)
    st = {"forwarded": 0, "dropped": 0, "freeze_mono": None, "freeze_wall_ns": None}
    st["stall_wall_ns"] = None
    first = [None]
    last = [None]  # the last sample before the freeze
    frozen = [None]  # the (names, positions, velocities, efforts) repeated after the freeze
    queue: deque = deque()  # (due monotonic time, message)

    def on_state(msg: JointState) -> None:
        now = time.monotonic()
        if first[0] is None:
            first[0] = now
        if a.freeze >= 0 and frozen[0] is None and now - first[0] >= a.freeze:
            st["freeze_mono"], st["freeze_wall_ns"] = now, time.time_ns()
            frozen[0] = last[0]
        _stall(a, st, now - first[0])
        if frozen[0] is not None:
            names, pos, vel, eff = frozen[0]
            msg.name, msg.position, msg.velocity, msg.effort = names, pos, vel, eff
        else:
            last[0] = (list(msg.name), list(msg.position), list(msg.velocity), list(msg.effort))
        if a.drop > 0 and rng.random() < a.drop:
            st["dropped"] += 1
            return
        if a.latency <= 0 and a.jitter <= 0:
            pub.publish(msg)
            st["forwarded"] += 1
            return
        due = now + a.latency + rng.uniform(0.0, a.jitter)
        due = max(due, queue[-1][0]) if queue else due  # in order
        queue.append((due, msg))

    ex = make_executor("events")
    ex.add_node(node)
    _wait_for_listener(ex, pub, a.duration)
    node.create_subscription(JointState, a.source, on_state, MEASUREMENT_QOS)
    _realtime(a.priority)
    import signal

    done = [False]
    for s in (signal.SIGINT, signal.SIGTERM):
        signal.signal(s, lambda *_: done.__setitem__(0, True))
    t_end = time.monotonic() + a.duration
    try:
        while not done[0] and time.monotonic() < t_end:
            wait = 0.01
            if queue:
                wait = max(0.0, min(wait, queue[0][0] - time.monotonic()))
            ex.spin_once(timeout_sec=wait)
            now = time.monotonic()
            while queue and queue[0][0] <= now:
                pub.publish(queue.popleft()[1])
                st["forwarded"] += 1
    finally:
        if a.stats:
            Path(a.stats).write_text(json.dumps(st))
        node.destroy_node()
        rclpy.shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main())
