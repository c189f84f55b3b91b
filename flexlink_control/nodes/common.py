"""Helpers shared by the nodes: parameter declaration from a schema, QoS, spinning."""

from __future__ import annotations

import sys
import time
from typing import Callable

import rclpy
from rcl_interfaces.msg import ParameterDescriptor
from rclpy.executors import ExternalShutdownException
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from flexlink_control.config import RtConfig
from flexlink_control.params import ParamSpec

__all__ = [
    "declare_schema",
    "LOOP_QOS",
    "MEASUREMENT_QOS",
    "TELEMETRY_QOS",
    "spin_node",
    "run_main",
    "make_executor",
]

#: QoS of the loop topics (measurements and commands): reliable, volatile,
#: keep last 100.  Reliable because best effort lost over half of the answers
#: on this machine (ros-notes); a history of 100 samples (0.1 s at 1 kHz)
#: lets a recorder that falls behind for a moment catch up without loss and
#: costs nothing while every reader keeps up.  Compatible with
#: ros2_control's joint_state_broadcaster and forward command controllers
#: (reliable, volatile).
LOOP_QOS = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=100,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.VOLATILE,
)

#: QoS of fo_smc's measurement subscription: as LOOP_QOS with a history of 1000 samples. The
#: observer needs every sample in order: a controller stalled for a moment (a loaded machine, a
#: second publisher on /joint_states doubling the traffic) catches up on its backlog instead of
#: dropping the oldest samples, which would put the observer out of step with the plant (seen
#: here: 4 % of the samples dropped and the arm 12 mrad off after 5 s).
MEASUREMENT_QOS = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=1000,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.VOLATILE,
)

#: QoS of the telemetry topics (ground truth, controller signals): nothing is
#: read from them in the loop, so a deep history (1 s at 1 kHz) protects
#: recordings.
TELEMETRY_QOS = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=1000,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.VOLATILE,
)


def declare_schema(node, schema: list[ParamSpec]) -> dict:
    """Declare every parameter of ``schema``; returns the flat {name: value} dict.

    Declared with dynamic typing so that ``duration:=20`` (an integer) for a
    double is accepted; the value is then checked and converted by the
    schema (:func:`flexlink_control.params.coerce`), which raises a
    :class:`~flexlink_control.errors.ConfigError` naming the parameter.
    """
    from flexlink_control.params import coerce

    out = {}
    for s in schema:
        desc = ParameterDescriptor(
            description=f"{s.description}" + (f" [{s.unit}]" if s.unit else ""),
            read_only=s.read_only,
            dynamic_typing=True,
        )
        p = node.declare_parameter(s.name, s.default, desc)
        v = p.value
        if v is not None and not isinstance(v, (str, bool, int, float)):
            v = list(v)
        out[s.name] = coerce(s, s.default if v is None else v)
    return out


def spin_node(node, executor, period: float = 0.05) -> None:
    """``spin_once`` loop: exits on SIGINT/SIGTERM (``EventsExecutor.spin()`` does not)."""
    executor.add_node(node)
    while rclpy.ok(context=node.context) and not getattr(node, "done", False):
        executor.spin_once(timeout_sec=period)


def run_main(make_and_run: Callable[[], int], args=None) -> int:
    """rclpy.init, run, and shut down cleanly on Ctrl-C, SIGTERM and fatal errors."""
    rclpy.init(args=args)
    code = 0
    try:
        code = make_and_run() or 0
    except (KeyboardInterrupt, ExternalShutdownException):
        code = 0
    except Exception:  # noqa: BLE001
        # A publish or wait racing a SIGINT/SIGTERM raises rclpy's RCLError on the
        # invalidated context: that is a clean stop, anything else is not.
        if rclpy.ok():
            raise
        code = 0
    finally:
        if rclpy.ok():
            rclpy.shutdown()
    return code


def publish(pub, msg, context) -> bool:
    """Publish; False if the publish failed because a signal is shutting the context down.

    rclpy's signal handler invalidates the middleware before the context reports that it is no
    longer ok, so a publish can fail with RCLError while ``rclpy.ok()`` is still True (seen in
    CI: "cannot publish data" at SIGTERM). The failure path waits up to 0.5 s for the context to
    stop; a failure without a shutdown is raised.
    """
    try:
        pub.publish(msg)
        return True
    except Exception:  # noqa: BLE001 - rclpy's RCLError has no public base class
        deadline = time.monotonic() + 0.5
        while rclpy.ok(context=context) and time.monotonic() < deadline:
            time.sleep(0.01)
        if rclpy.ok(context=context):
            raise
        return False


def fatal(node_name: str, message: str) -> int:
    print(f"[FATAL] [{node_name}]: {message}", file=sys.stderr, flush=True)
    return 1


def make_executor(kind: str, context=None):
    """'events' (rclpy.experimental.EventsExecutor) or 'single' (SingleThreadedExecutor)."""
    from flexlink_control.errors import FlexlinkError

    if kind == "events":
        from rclpy.experimental import EventsExecutor

        return EventsExecutor(context=context)
    if kind == "single":
        from rclpy.executors import SingleThreadedExecutor

        return SingleThreadedExecutor(context=context)
    raise FlexlinkError(f"executor must be 'events' or 'single'; got {kind!r}")


def apply_realtime(node) -> None:
    """The ``rt.*`` parameters of a node applied to its process, with one INFO line."""
    rt = RtConfig.from_params(node.params)
    done = realtime_setup(
        node.get_logger(), priority=rt.priority, cpus=list(rt.cpus) or None, gc_mode=rt.gc
    )
    if done:
        node.get_logger().info("real-time setup: " + ", ".join(done))


def realtime_setup(
    logger, *, priority: int = 0, cpus: list[int] | None = None, gc_mode: str = "freeze"
) -> list[str]:
    """Process-level real-time measures for a loop node; returns what was applied.

    * ``gc_mode``: 'freeze' moves every object alive after start-up out of the
      cyclic collector's reach and disables automatic collection (the loop
      allocates only short-lived, acyclic objects; measured effect in
      docs/performance.md); 'default' leaves the collector alone.
    * ``priority`` > 0: SCHED_FIFO at that priority (needs CAP_SYS_NICE; a
      warning, not an error, when refused).
    * ``cpus``: pin the process to these CPUs.
    """
    import gc
    import os

    done = []
    if gc_mode == "freeze":
        gc.collect()
        gc.freeze()
        gc.disable()
        done.append("gc frozen and disabled")
    elif gc_mode != "default":
        raise ValueError(f"gc must be 'freeze' or 'default'; got {gc_mode!r}")
    if priority > 0:
        try:
            os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(priority))
            done.append(f"SCHED_FIFO {priority}")
        except (PermissionError, OSError) as exc:
            logger.warning(f"cannot set SCHED_FIFO priority {priority}: {exc}")
    if cpus:
        try:
            os.sched_setaffinity(0, set(cpus))
            done.append(f"CPUs {sorted(cpus)}")
        except OSError as exc:
            logger.warning(f"cannot pin to CPUs {cpus}: {exc}")
    return done
