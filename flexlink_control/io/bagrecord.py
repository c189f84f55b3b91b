"""Recording the loop's topics into a rosbag2 directory (the work of ``flexlink record``).

Recording takes the serialized CDR of every message straight from rclpy (``raw=True``
subscriptions in one wait set of the recorder's own, ``nodes.waitloop.TakerSet``) and hands it
to the rosbags writer: no message is deserialized or serialized again. Each message's info
carries its publisher's sequence number: a gap in it is a lost message, counted per topic and
said at the end (``flexlink record`` exits 1 when it lost any, unless ``--allow-loss``). The
bag is a standard rosbag2 directory (metadata.yaml plus MCAP or sqlite3 storage), readable by
``ros2 bag info``, ``ros2 bag play``, Foxglove and PlotJuggler.
"""

from __future__ import annotations

import json
import sys
import time
from pathlib import Path

from flexlink_control.io.bagerrors import BagError

__all__ = ["DEFAULT_TOPICS", "Counts", "record"]

#: The loop's topics and their types.
DEFAULT_TOPICS = {
    "/joint_states": "sensor_msgs/msg/JointState",
    "/effort_controller/commands": "std_msgs/msg/Float64MultiArray",
    "/fo_smc/signals": "std_msgs/msg/Float64MultiArray",
    "/plant_sim/ground_truth": "std_msgs/msg/Float64MultiArray",
}


#: where the recorded nodes' parameters go in the bag's metadata.yaml (``custom_data``)
PARAMETERS_KEY = "flexlink/parameters"
#: where the recorder's count of lost messages goes (``{"lost": {topic: n}, "stored": {topic:
#: n}}``): the tools that read the bag name the cause of a gap with it
LOSSES_KEY = "flexlink/losses"


class _NodeParameters:
    """The parameters of every node in the graph (the recorder's own aside), read once per node
    from its parameter services (rcl_interfaces ListParameters, then GetParameters, both
    asynchronous so that recording never waits), for the bag's metadata: what a report needs
    to show the arm and the design that ran.
    """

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


class _Recorder:
    """One recording: the node, the writer, a subscription per topic (raw CDR straight to the
    writer), the topics still to appear, and the stop rules.
    """

    def __init__(self, out: Path, topics: dict[str, str], plugin, quiet: bool) -> None:
        import rclpy
        from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
        from rosbags.typesys import Stores, get_typestore

        from flexlink_control.nodes.common import make_executor

        self.out, self.topics, self.plugin, self.quiet = out, topics, plugin, quiet
        self.typestore = get_typestore(Stores.ROS2_KILTED)
        rclpy.init()
        self.node = rclpy.create_node("flexlink_recorder")
        self.ex = make_executor("events")
        self.ex.add_node(self.node)
        self.counts = {t: 0 for t in topics}
        self.lost = {t: 0 for t in topics}
        self.gaps: dict[str, list] = {t: [] for t in topics}  # (s after the start, n lost)
        self._seq: dict = {}  # (topic, publisher gid) -> the last sequence number stored
        self._conns: list = []  # (connection, topic) per subscription of the TakerSet
        self.takers = None
        self.writer = None
        self.params = _NodeParameters(self.node)
        self.unknown = [t for t, ty in topics.items() if not ty]
        self.qos = QoSProfile(
            history=HistoryPolicy.KEEP_LAST,
            depth=1000,
            reliability=ReliabilityPolicy.RELIABLE,
            durability=DurabilityPolicy.VOLATILE,
        )
        self.first: float | None = None  # monotonic time of the first message, and the last
        self.last = 0.0

    def say(self, text: str) -> None:
        if not self.quiet:
            print(text, file=sys.stderr, flush=True)

    def appeared(self) -> list[str]:
        """The listed topics without a type that the graph has now, their types recorded."""
        known = dict(self.node.get_topic_names_and_types())
        found = [t for t in self.unknown if known.get(t)]
        for t in found:
            self.topics[t] = known[t][0]
            self.unknown.remove(t)
        return found

    def discover(self, seconds: float) -> None:
        """Resolve topics given without a type, for ``seconds`` at most: the rest is picked up
        as it appears (:meth:`run`).
        """
        t_end = time.monotonic() + seconds
        while self.unknown and time.monotonic() < t_end:
            self.ex.spin_once(timeout_sec=0.1)
            self.appeared()
            if any(self.topics.values()) and len(self.unknown) < len(self.topics):
                break  # something to record already

    def open(self) -> None:
        from rosbags.rosbag2 import Writer

        from flexlink_control.nodes.waitloop import TakerSet

        self.writer = Writer(self.out, version=9, storage_plugin=self.plugin)
        self.writer.open()
        self.takers = TakerSet(self.node)
        self.t_open = time.monotonic()
        for topic, typ in self.topics.items():
            if typ:
                self.subscribe(topic, typ)

    def subscribe(self, topic: str, typ: str) -> None:
        conn = self.writer.add_connection(topic, typ, typestore=self.typestore)
        self.takers.add(_ros_type(typ), topic, self.qos, raw=True)
        self._conns.append((conn, topic))

    def take(self, timeout: float) -> int:
        """Wait up to ``timeout`` s; store every message waiting then; returns how many."""
        got = self.takers.wait(int(timeout * 1e9))
        if not got:
            return 0
        write, counts, conns, seqs = self.writer.write, self.counts, self._conns, self._seq
        now_ns = time.time_ns()
        for i, data, info in got:
            conn, topic = conns[i]
            write(conn, now_ns, data)
            counts[topic] += 1
            seq = info.get("publication_sequence_number")
            gid = info.get("publisher_gid")
            if seq is not None and gid is not None:
                key = (topic, bytes(gid["data"]))
                last = seqs.get(key)
                if last is not None and seq > last + 1:
                    n = seq - last - 1
                    self.lost[topic] += n
                    self.gaps[topic].append((time.monotonic() - self.t_open, n))
                if last is None or seq > last:
                    seqs[key] = seq
        self.last = time.monotonic()
        if self.first is None:
            self.first = self.last
        return len(got)

    def losses(self) -> list[str]:
        """One line per topic that lost messages: how many, in how many gaps, where."""
        out = []
        for t, n in self.lost.items():
            if not n:
                continue
            g = self.gaps[t]
            where = ", ".join(f"{k} at {s:.2f} s" for s, k in g[:5])
            where += " ..." if len(g) > 5 else ""
            total = self.counts[t] + n
            out.append(
                f"{t}: lost {n} of {total} messages ({100 * n / total:.2f} %) in {len(g)} gap(s): "
                f"{where} after the recording started"
            )
        return out

    def wait_for(self, publishers: list[str]) -> None:
        """Return once every topic of ``publishers`` has a publisher (30 s at most), then half a
        second more for the match to settle.
        """
        import rclpy

        node = self.node
        t_end = time.monotonic() + 30.0
        while rclpy.ok() and any(node.count_publishers(t) < 1 for t in publishers):
            self.ex.spin_once(timeout_sec=0.05)
            if time.monotonic() > t_end:
                missing = [t for t in publishers if node.count_publishers(t) < 1]
                raise BagError("no publisher appeared on " + ", ".join(missing))
        t_end = time.monotonic() + 0.5
        while rclpy.ok() and time.monotonic() < t_end:
            self.ex.spin_once(timeout_sec=0.05)

    def run(self, duration: float, until_idle: float, topic_timeout: float) -> None:
        """Record until a stop rule holds (or the context shuts down)."""
        import rclpy

        t0 = time.monotonic()
        t_graph = t_params = t_spin = t0
        while rclpy.ok():
            self.take(0.02)
            now = time.monotonic()
            if now - t_spin >= 0.1:  # the parameter clients and the graph, between takes
                t_spin = now
                self.ex.spin_once(timeout_sec=0.0)
            if now - t_params >= 0.5:  # the nodes that appeared since: their parameters
                t_params = now
                self.params.poll()
            if self.unknown and now - t_graph >= 0.1:
                t_graph = now
                self._pick_up(now - t0, topic_timeout)
            if duration > 0 and now - t0 >= duration:
                return
            if until_idle > 0 and self.first is not None and now - self.last >= until_idle:
                return

    def _pick_up(self, elapsed: float, topic_timeout: float) -> None:
        """Subscribe to the listed topics that appeared; fail past ``topic_timeout``."""
        for t in self.appeared():
            self.subscribe(t, self.topics[t])
            self.say(
                f"recording {t} ({self.topics[t]}) from now on: it appeared {elapsed:.1f} s after"
                " the start"
            )
        if self.unknown and topic_timeout > 0 and elapsed > topic_timeout:
            raise BagError(
                f"topic(s) {', '.join(self.unknown)} did not appear within {topic_timeout:g} s"
                " (--topic-timeout)"
            )

    def close(self) -> None:
        """Close the bag properly (with the nodes' parameters) and the node."""
        import rclpy

        if self.writer is not None:
            try:
                while self.takers is not None and self.take(0.0):
                    pass  # what arrived last
            except Exception:  # noqa: BLE001 - the context may be shutting down
                pass
            try:
                self.params.poll()  # answers that arrived last
            except Exception:  # noqa: BLE001 - the context may be shutting down
                pass
            if self.params.values:
                self.writer.set_custom_data(PARAMETERS_KEY, json.dumps(self.params.values))
            self.writer.set_custom_data(
                LOSSES_KEY, json.dumps({"lost": self.lost, "stored": dict(self.counts)})
            )
            self.params.close()
            self.writer.close()
        try:
            self.node.destroy_node()
        except Exception:  # noqa: BLE001 - context already gone
            pass
        if rclpy.ok():
            rclpy.shutdown()


class Counts(dict):
    """The messages stored per topic; ``lost``: the messages lost per topic (gaps in their
    publishers' sequence numbers).

    Parameters
    ----------
    counts : dict of str to int
        The messages stored per topic.
    lost : dict of str to int
        The messages lost per topic.
    """

    def __init__(self, counts: dict, lost: dict) -> None:
        super().__init__(counts)
        self.lost = dict(lost)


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
    nice: int = 0,
) -> Counts:
    """Record ``topics`` into a new bag at ``out``; returns the message count per topic (and,
    as ``.lost``, the messages lost per topic).

    A topic given without a type is recorded from the moment it appears in the graph (its type
    read there), as ``ros2 bag record`` does: a recorder started before the node that publishes
    it loses nothing that node sends. The bag is closed properly in every case.

    Parameters
    ----------
    out : str or Path
        The new bag directory (must not exist).
    topics : dict of str to str, optional
        ``{name: type}``, a type ``''`` to discover; default :data:`DEFAULT_TOPICS`.
    storage : str
        ``mcap`` or ``sqlite3``.
    duration : float
        Stop after this many seconds (0: never).
    until_idle : float
        Stop when no message arrived for this many seconds after the first one (0: never).
    discover : float
        Seconds to resolve topics without a type before the recording starts.
    ready_file : str, optional
        A file written once the recording is ready.
    wait_publishers : list of str, optional
        Topics that must have a publisher before the recording is ready.
    quiet : bool
        Print nothing.
    topic_timeout : float
        > 0: fail (BagError) when a listed topic has not appeared by then.
    nice : int
        Lower the recorder's scheduling priority by this much (``os.nice``; every thread the
        recorder starts inherits it) so that it yields the CPU to the loop it records.
    """
    from rclpy.executors import ExternalShutdownException
    from rosbags.rosbag2 import StoragePlugin

    out = Path(out)
    if out.exists():
        raise BagError(f"{out} exists already; flexlink record writes a new bag")
    plugin = {"mcap": StoragePlugin.MCAP, "sqlite3": StoragePlugin.SQLITE3}.get(storage)
    if plugin is None:
        raise BagError(f"--storage must be mcap or sqlite3; got {storage!r}")
    if nice:
        if not 0 < nice <= 19:
            raise BagError(f"--nice must be in 1..19 (0: unchanged); got {nice}")
        import os

        os.nice(nice)
    rec = _Recorder(out, dict(DEFAULT_TOPICS if topics is None else topics), plugin, quiet)
    try:
        rec.discover(discover)
        rec.open()
        if wait_publishers:  # not ready before the given publishers are matched
            rec.wait_for(wait_publishers)
        if ready_file:
            Path(ready_file).write_text("ready\n")
        now_rec = [t for t in rec.topics if t not in rec.unknown]
        rec.say(
            f"recording {', '.join(now_rec) or 'nothing yet'} into {out} ({storage}); "
            + (f"waiting for {', '.join(rec.unknown)}; " if rec.unknown else "")
            + "Ctrl-C to stop"
        )
        rec.run(duration, until_idle, topic_timeout)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        rec.close()
    if not quiet:
        print("recorded " + ", ".join(f"{t}: {n}" for t, n in rec.counts.items()), file=sys.stderr)
        if rec.unknown:
            print(f"never appeared: {', '.join(rec.unknown)}", file=sys.stderr)
    for line in rec.losses():  # said even with --quiet: a bag with gaps must not pass unnoticed
        print(f"flexlink record: {line}", file=sys.stderr)
    return Counts(rec.counts, lost=rec.lost)


def parse_topics(items: list[str] | None) -> dict | None:
    if not items:
        return None
    out = {}
    for it in items:
        name, _, typ = it.partition(":")
        out[name] = typ or DEFAULT_TOPICS.get(name, "")
    return out
