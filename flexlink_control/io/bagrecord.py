"""``flexlink record``: the loop's topics into a rosbag2 directory.

Recording takes the serialized CDR of every message straight from rclpy
(``raw=True`` subscriptions) and hands it to the rosbags writer: no message is
deserialized or serialized again.  The bag is a standard rosbag2 directory
(metadata.yaml plus MCAP or sqlite3 storage), readable by ``ros2 bag info``,
``ros2 bag play``, Foxglove and PlotJuggler.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

from flexlink_control.io.bagerrors import BagError

__all__ = ["DEFAULT_TOPICS", "record", "add_subcommand"]

#: The loop's topics and their types.
DEFAULT_TOPICS = {
    "/joint_states": "sensor_msgs/msg/JointState",
    "/effort_controller/commands": "std_msgs/msg/Float64MultiArray",
    "/fo_smc/signals": "sensor_msgs/msg/JointState",
    "/plant_sim/ground_truth": "sensor_msgs/msg/JointState",
}


#: where the recorded nodes' parameters go in the bag's metadata.yaml (``custom_data``)
PARAMETERS_KEY = "flexlink/parameters"


class _NodeParameters:
    """The parameters of every node in the graph (the recorder's own aside), read once per node
    from its parameter services (rcl_interfaces ListParameters, then GetParameters, both
    asynchronous so that recording never waits), for the bag's metadata: what a report needs
    to show the arm and the design that ran."""

    def __init__(self, node) -> None:
        self.node = node
        self.values: dict[str, dict] = {}
        self._pending: dict[str, tuple] = {}  # fqn -> (future, names or None while listing)
        self._clients: dict[str, tuple] = {}

    def poll(self) -> None:
        from rcl_interfaces.srv import GetParameters, ListParameters
        from rclpy.parameter import parameter_value_to_python

        me = self.node.get_fully_qualified_name()
        for name, ns in self.node.get_node_names_and_namespaces():
            fqn = ns.rstrip("/") + "/" + name
            if fqn == me or fqn in self.values or fqn in self._pending:
                continue
            if fqn not in self._clients:
                self._clients[fqn] = (
                    self.node.create_client(ListParameters, f"{fqn}/list_parameters"),
                    self.node.create_client(GetParameters, f"{fqn}/get_parameters"),
                )
            lc = self._clients[fqn][0]
            if lc.service_is_ready():
                self._pending[fqn] = (lc.call_async(ListParameters.Request()), None)
        for fqn, (fut, names) in list(self._pending.items()):
            if not fut.done():
                continue
            del self._pending[fqn]
            res = fut.result()
            if res is None:
                continue
            if names is None:  # listed: now their values
                names = list(res.result.names)
                req = GetParameters.Request(names=names)
                self._pending[fqn] = (self._clients[fqn][1].call_async(req), names)
            else:
                self.values[fqn] = {
                    n: parameter_value_to_python(v) for n, v in zip(names, res.values, strict=True)
                }

    def close(self) -> None:
        for pair in self._clients.values():
            for c in pair:
                try:
                    self.node.destroy_client(c)
                except Exception:  # noqa: BLE001 - the context may be gone
                    pass


def _ros_type(name: str):
    pkg, _, typ = name.split("/")
    mod = __import__(f"{pkg}.msg", fromlist=[typ])
    return getattr(mod, typ)


def record(
    out: str | Path,
    topics: dict[str, str] | None = None,
    *,
    storage: str = "mcap",
    duration: float = 0.0,
    until_idle: float = 0.0,
    discover: float = 2.0,
    ready_file: str | None = None,
    wait_publishers: list[str] | None = None,
    quiet: bool = False,
    topic_timeout: float = 0.0,
) -> dict[str, int]:
    """Record ``topics`` ({name: type, or '' to discover}) into a new bag at ``out``.

    A topic given without a type is recorded from the moment it appears in the graph (its type
    read there), as ``ros2 bag record`` does: a recorder started before the node that publishes
    it loses nothing that node sends. ``topic_timeout`` > 0: fail (BagError) when a listed topic
    has not appeared by then. Stops on SIGINT/SIGTERM, after ``duration`` seconds (0: never),
    or when no message arrived for ``until_idle`` seconds after the first one (0: never).
    The bag is closed properly in every case.  Returns the message count per topic.
    """
    import rclpy
    from rclpy.executors import ExternalShutdownException
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
    from rosbags.rosbag2 import StoragePlugin, Writer
    from rosbags.typesys import Stores, get_typestore

    from flexlink_control.nodes.common import make_executor

    out = Path(out)
    if out.exists():
        raise BagError(f"{out} exists already; flexlink record writes a new bag")
    plugin = {"mcap": StoragePlugin.MCAP, "sqlite3": StoragePlugin.SQLITE3}.get(storage)
    if plugin is None:
        raise BagError(f"--storage must be mcap or sqlite3; got {storage!r}")
    topics = dict(DEFAULT_TOPICS if topics is None else topics)
    typestore = get_typestore(Stores.ROS2_KILTED)
    rclpy.init()
    node = rclpy.create_node("flexlink_recorder")
    ex = make_executor("events")
    ex.add_node(node)
    counts = {t: 0 for t in topics}
    writer = None
    params = _NodeParameters(node)
    try:
        # Topics given without a type: resolved from the graph, now (after ``discover`` s of
        # discovery at most) or in the loop below when they appear.
        unknown = [t for t, ty in topics.items() if not ty]
        t_end = time.monotonic() + discover
        while unknown and time.monotonic() < t_end:
            ex.spin_once(timeout_sec=0.1)
            known = dict(node.get_topic_names_and_types())
            for t in list(unknown):
                if known.get(t):
                    topics[t] = known[t][0]
                    unknown.remove(t)
            if any(topics[t] for t in topics) and len(unknown) < len(topics):
                break  # something to record already: the rest is picked up as it appears
        writer = Writer(out, version=9, storage_plugin=plugin)
        writer.open()
        qos = QoSProfile(
            history=HistoryPolicy.KEEP_LAST,
            depth=1000,
            reliability=ReliabilityPolicy.RELIABLE,
            durability=DurabilityPolicy.VOLATILE,
        )
        last = [0.0]
        first = [None]
        write = writer.write

        def subscribe(topic: str, typ: str) -> None:
            conn = writer.add_connection(topic, typ, typestore=typestore)

            def cb(data, conn=conn, topic=topic):
                now = time.time_ns()
                write(conn, now, data)
                counts[topic] += 1
                last[0] = time.monotonic()
                if first[0] is None:
                    first[0] = last[0]

            node.create_subscription(_ros_type(typ), topic, cb, qos, raw=True)

        for topic, typ in topics.items():
            if typ:
                subscribe(topic, typ)
        if wait_publishers:
            # Do not report ready before the given publishers are matched.
            t_end = time.monotonic() + 30.0
            while rclpy.ok() and any(node.count_publishers(t) < 1 for t in wait_publishers):
                ex.spin_once(timeout_sec=0.05)
                if time.monotonic() > t_end:
                    raise BagError(
                        "no publisher appeared on "
                        + ", ".join(t for t in wait_publishers if node.count_publishers(t) < 1)
                    )
            t_end = time.monotonic() + 0.5
            while rclpy.ok() and time.monotonic() < t_end:
                ex.spin_once(timeout_sec=0.05)
        if ready_file:
            Path(ready_file).write_text("ready\n")
        if not quiet:
            now_rec = [t for t in topics if t not in unknown]
            print(
                f"recording {', '.join(now_rec) or 'nothing yet'} into {out} ({storage}); "
                + (f"waiting for {', '.join(unknown)}; " if unknown else "")
                + "Ctrl-C to stop",
                file=sys.stderr,
                flush=True,
            )
        t0 = time.monotonic()
        t_graph = t_params = t0
        while rclpy.ok():
            ex.spin_once(timeout_sec=0.05)
            now = time.monotonic()
            if now - t_params >= 0.5:  # the nodes that appeared since: their parameters
                t_params = now
                params.poll()
            if unknown and now - t_graph >= 0.1:  # a listed topic that appeared: record it
                t_graph = now
                known = dict(node.get_topic_names_and_types())
                for t in list(unknown):
                    if known.get(t):
                        topics[t] = known[t][0]
                        unknown.remove(t)
                        subscribe(t, topics[t])
                        if not quiet:
                            print(
                                f"recording {t} ({topics[t]}) from now on: it appeared "
                                f"{now - t0:.1f} s after the start",
                                file=sys.stderr,
                                flush=True,
                            )
                if unknown and topic_timeout > 0 and now - t0 > topic_timeout:
                    raise BagError(
                        f"topic(s) {', '.join(unknown)} did not appear within {topic_timeout:g} s"
                        " (--topic-timeout)"
                    )
            if duration > 0 and now - t0 >= duration:
                break
            if until_idle > 0 and first[0] is not None and now - last[0] >= until_idle:
                break
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        if writer is not None:
            if params is not None:
                try:
                    params.poll()  # answers that arrived last
                except Exception:  # noqa: BLE001 - the context may be shutting down
                    pass
                if params.values:
                    writer.set_custom_data(PARAMETERS_KEY, json.dumps(params.values))
                params.close()
            writer.close()
        try:
            node.destroy_node()
        except Exception:  # noqa: BLE001 - context already gone
            pass
        if rclpy.ok():
            rclpy.shutdown()
    if not quiet:
        print("recorded " + ", ".join(f"{t}: {n}" for t, n in counts.items()), file=sys.stderr)
        if unknown:
            print(f"never appeared: {', '.join(unknown)}", file=sys.stderr)
    return counts


def _parse_topics(items: list[str] | None) -> dict | None:
    if not items:
        return None
    out = {}
    for it in items:
        name, _, typ = it.partition(":")
        out[name] = typ or DEFAULT_TOPICS.get(name, "")
    return out


def cmd_record(a: argparse.Namespace) -> int:
    counts = record(
        a.out,
        _parse_topics(a.topics),
        storage=a.storage,
        duration=a.duration,
        until_idle=a.until_idle,
        ready_file=a.ready_file,
        wait_publishers=a.wait_publishers,
        quiet=a.quiet,
        topic_timeout=a.topic_timeout,
    )
    if a.json:
        print(json.dumps(counts))
    return 0


def add_subcommand(sub) -> None:
    p = sub.add_parser(
        "record", help="record the loop's topics into a rosbag2 directory (MCAP by default)"
    )
    p.add_argument("--out", required=True, help="new bag directory")
    p.add_argument(
        "--topics",
        nargs="+",
        help="topics to record, as /name or /name:pkg/msg/Type (default: the loop's topics)",
    )
    p.add_argument("--storage", choices=("mcap", "sqlite3"), default="mcap")
    p.add_argument(
        "--duration",
        type=float,
        default=0.0,
        help="stop after this many seconds (0: run until Ctrl-C)",
    )
    p.add_argument(
        "--until-idle",
        type=float,
        default=0.0,
        help="stop when nothing arrived for this many seconds after the first message",
    )
    p.add_argument("--ready-file", help=argparse.SUPPRESS)
    p.add_argument(
        "--wait-publishers", nargs="+", help="start only when these topics have publishers"
    )
    p.add_argument(
        "--topic-timeout",
        type=float,
        default=0.0,
        metavar="SECONDS",
        help="fail (exit 2) when a listed topic has not appeared by then (default 0: wait as "
        "long as the recording runs; a topic is recorded from the moment it appears)",
    )
    p.add_argument("--json", action="store_true", help="print the counts per topic as JSON")
    p.add_argument("--quiet", action="store_true")
    p.set_defaults(func=cmd_record)
