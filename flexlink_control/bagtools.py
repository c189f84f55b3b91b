"""``flexlink record`` and ``flexlink report``: rosbag2 recording and the paper's figures.

Recording takes the serialized CDR of every message straight from rclpy
(``raw=True`` subscriptions) and hands it to the rosbags writer: no message is
deserialized or serialized again.  The bag is a standard rosbag2 directory
(metadata.yaml plus MCAP or sqlite3 storage), readable by ``ros2 bag info``,
``ros2 bag play``, Foxglove and PlotJuggler.

The report reads bags from ``flexlink record`` and from ``ros2 bag record``,
in either storage, with ``rosbags.highlevel.AnyReader``.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from pathlib import Path

import numpy as np

from .errors import FlexlinkError

__all__ = ["add_subcommands", "record", "read_run", "report", "DEFAULT_TOPICS"]

#: The loop's topics and their types.
DEFAULT_TOPICS = {
    "/joint_states": "sensor_msgs/msg/JointState",
    "/effort_controller/commands": "std_msgs/msg/Float64MultiArray",
    "/fo_smc/signals": "sensor_msgs/msg/JointState",
    "/plant_sim/ground_truth": "sensor_msgs/msg/JointState",
}


class BagError(FlexlinkError):
    """A bag that is missing, empty, corrupt or lacks what is needed."""


# ----------------------------------------------------------------------------
# Recording
# ----------------------------------------------------------------------------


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
) -> dict[str, int]:
    """Record ``topics`` ({name: type, or '' to discover}) into a new bag at ``out``.

    Stops on SIGINT/SIGTERM, after ``duration`` seconds (0: never), or when no
    message arrived for ``until_idle`` seconds after the first one (0: never).
    The bag is closed properly in every case.  Returns the message count per topic.
    """
    import rclpy
    from rclpy.executors import ExternalShutdownException
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
    from rosbags.rosbag2 import StoragePlugin, Writer
    from rosbags.typesys import Stores, get_typestore

    from .nodes.common import make_executor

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
    try:
        # Resolve the types of topics given without one.
        unknown = [t for t, ty in topics.items() if not ty]
        t_end = time.monotonic() + discover
        while unknown and time.monotonic() < t_end:
            ex.spin_once(timeout_sec=0.1)
            known = dict(node.get_topic_names_and_types())
            for t in list(unknown):
                if t in known and known[t]:
                    topics[t] = known[t][0]
                    unknown.remove(t)
        if unknown:
            raise BagError(
                f"cannot find the type of topic(s) {', '.join(unknown)}; give it as "
                "TOPIC:pkg/msg/Type"
            )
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

        for topic, typ in topics.items():
            conn = writer.add_connection(topic, typ, typestore=typestore)

            def cb(data, conn=conn, topic=topic):
                now = time.time_ns()
                write(conn, now, data)
                counts[topic] += 1
                last[0] = time.monotonic()
                if first[0] is None:
                    first[0] = last[0]

            node.create_subscription(_ros_type(typ), topic, cb, qos, raw=True)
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
            print(
                f"recording {', '.join(topics)} into {out} ({storage}); Ctrl-C to stop",
                file=sys.stderr,
                flush=True,
            )
        t0 = time.monotonic()
        while rclpy.ok():
            ex.spin_once(timeout_sec=0.05)
            now = time.monotonic()
            if duration > 0 and now - t0 >= duration:
                break
            if until_idle > 0 and first[0] is not None and now - last[0] >= until_idle:
                break
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        if writer is not None:
            writer.close()
        try:
            node.destroy_node()
        except Exception:  # noqa: BLE001 - context already gone
            pass
        if rclpy.ok():
            rclpy.shutdown()
    if not quiet:
        print("recorded " + ", ".join(f"{t}: {n}" for t, n in counts.items()), file=sys.stderr)
    return counts


# ----------------------------------------------------------------------------
# Reading
# ----------------------------------------------------------------------------


def _stamp(msg) -> float:
    return msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9


def read_run(bag: str | Path) -> dict:
    """The loop's signals from a bag, as arrays (one row per measurement)."""
    from rosbags.highlevel import AnyReader, AnyReaderError
    from rosbags.typesys import Stores, get_typestore

    bag = Path(bag)
    if not bag.exists():
        raise BagError(f"no bag at {bag}")
    if bag.is_dir() and not (bag / "metadata.yaml").exists():
        raise BagError(f"{bag} is not a rosbag2 directory: metadata.yaml is missing")
    try:
        reader = AnyReader([bag], default_typestore=get_typestore(Stores.ROS2_KILTED))
        reader.open()
    except (AnyReaderError, Exception) as exc:  # noqa: BLE001 - rosbags raises several kinds
        raise BagError(
            f"cannot read bag {bag}: "
            f"{str(exc).splitlines()[0] if str(exc) else type(exc).__name__}"
        ) from None
    try:
        names = {c.topic for c in reader.connections}
        need = ["/joint_states", "/fo_smc/signals"]
        missing = [t for t in need if t not in names]
        if reader.message_count == 0:
            raise BagError(f"bag {bag} holds no messages")
        if missing:
            raise BagError(
                f"bag {bag} lacks topic(s) {', '.join(missing)} (it has "
                f"{', '.join(sorted(names)) or 'none'})"
            )
        data: dict[str, list] = {"js": [], "sig": [], "gt": [], "cmd": []}
        key = {
            "/joint_states": "js",
            "/fo_smc/signals": "sig",
            "/plant_sim/ground_truth": "gt",
            "/effort_controller/commands": "cmd",
        }
        conns = [c for c in reader.connections if c.topic in key]
        try:
            for conn, t_ns, raw in reader.messages(connections=conns):
                msg = reader.deserialize(raw, conn.msgtype)
                data[key[conn.topic]].append((t_ns, msg))
        except Exception as exc:  # noqa: BLE001
            raise BagError(f"cannot read bag {bag}: {exc}") from None
    finally:
        reader.close()
    return _assemble(data, bag)


def _assemble(data: dict, bag: Path) -> dict:
    js = data["js"]
    sig = data["sig"]
    if not js or not sig:
        raise BagError(
            f"bag {bag} has no messages on {'/joint_states' if not js else '/fo_smc/signals'}"
        )
    # Joint names: the first two entries of the plant's JointState are hub, tip.
    t_js = np.array([_stamp(m) for _, m in js])
    yc = np.array([m.position[0] for _, m in js])
    yt = np.array([m.position[1] for _, m in js])
    names = list(sig[0][1].name)
    idx = {n: i for i, n in enumerate(names)}
    sig_t = np.array([_stamp(m) for _, m in sig])
    sig_v = np.array([list(m.position) for _, m in sig])
    t0 = sig_t[0]
    run = {
        "t": sig_t - t0,
        "sigma": sig_v[:, idx["sigma"]],
        "u": sig_v[:, idx["u_applied"]],
        "u_raw": sig_v[:, idx["u"]],
        "theta_d": sig_v[:, idx["theta_d"]],
    }
    # Measurements and ground truth aligned on the controller's stamps.
    pos = {round(s * 1e9): i for i, s in enumerate(t_js)}
    sel = np.array([pos.get(round(s * 1e9), -1) for s in sig_t])
    ok = sel >= 0
    run["theta_c"] = np.where(ok, yc[sel], np.nan)
    run["theta_t"] = np.where(ok, yt[sel], np.nan)
    if data["gt"]:
        gt_t = {round(_stamp(m) * 1e9): m for _, m in data["gt"]}
        th, tip = [], []
        for s in sig_t:
            m = gt_t.get(round(s * 1e9))
            th.append(m.position[0] if m is not None else np.nan)
            tip.append(m.position[3] if m is not None else np.nan)
        run["theta"] = np.array(th)
        run["tip_true"] = np.array(tip)
    # Loop timing from stamps and receive times.
    per = np.diff(t_js)
    recv_js = np.array([t for t, _ in js], dtype=np.int64)
    recv_cmd = np.array([t for t, _ in data["cmd"]], dtype=np.int64)
    n = min(recv_js.size, recv_cmd.size)
    lat = (recv_cmd[:n] - recv_js[:n]) * 1e-9 if n else np.array([])
    run["timing"] = {
        "measurements": int(t_js.size),
        "controller_steps": int(sig_t.size),
        "commands": int(recv_cmd.size),
        "measurement_rate_hz": float((t_js.size - 1) / (t_js[-1] - t_js[0]))
        if t_js.size > 1 and t_js[-1] > t_js[0]
        else None,
        "period_median_us": float(np.median(per) * 1e6) if per.size else None,
        "period_jitter_std_us": float(np.std(per) * 1e6) if per.size else None,
        "unanswered_measurements": int(t_js.size - sig_t.size),
        "command_latency_at_recorder_p50_us": float(np.percentile(lat, 50) * 1e6)
        if lat.size
        else None,
        "command_latency_at_recorder_p99_us": float(np.percentile(lat, 99) * 1e6)
        if lat.size
        else None,
        "command_latency_at_recorder_max_us": float(np.max(lat) * 1e6) if lat.size else None,
    }
    return run


def report(
    bag: str | Path,
    out: str | Path,
    *,
    overlay: bool = False,
    controller: str | None = None,
    plant: str | None = None,
    scenario: str | None = None,
) -> dict:
    """Figures and metrics.json from a bag; with ``overlay``, side by side with the offline
    simulation.
    """
    from .plotting import paper_figures
    from .simulate import Trajectory, metrics

    run = read_run(bag)
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    t = run["t"]
    tip = run.get("tip_true", run["theta_t"])
    tr = Trajectory(
        t=t,
        theta=run.get("theta", np.full_like(t, np.nan)),
        theta_c=run["theta_c"],
        theta_t=run["theta_t"],
        theta_d=run["theta_d"],
        sigma=run["sigma"],
        u=run["u"],
        u_raw=run["u_raw"],
        tip_true=np.where(np.isfinite(tip), tip, run["theta_t"]),
    )
    m = metrics(tr)
    m["tip_source"] = "ground truth" if "tip_true" in run else "measured theta_t"
    m["timing"] = run["timing"]
    ov = None
    if overlay:
        ov, diff = _offline_overlay(run, controller, plant, scenario)
        m["offline_comparison"] = diff
    cols = tr.as_columns()
    if "theta" not in run:
        cols.pop("theta")
    paper_figures(
        cols,
        out,
        title=f"ROS run{(', ' + scenario) if scenario else ''}",
        overlay=ov,
        u_max=float(np.max(np.abs(run["u"]))) or None,
    )
    (out / "metrics.json").write_text(json.dumps(_clean(m), indent=2) + "\n")
    return m


def _offline_overlay(run: dict, controller, plant, scenario):
    from .assembly import build_controller, build_design, build_plant, build_reference
    from .cli import _controller_params, _plant_params
    from .simulate import run_closed_loop

    c = _controller_params(controller)
    p = _plant_params(plant)
    if scenario:
        c["reference.mode"] = scenario
    d = build_design(c)
    duration = float(run["t"][-1])
    tr = run_closed_loop(build_controller(d, c), build_plant(p), build_reference(c), duration)
    n = min(tr.t.size, run["t"].size)
    cols = tr.as_columns()
    diff = {}
    for k, key_run in (
        ("theta_t", "tip_true" if "tip_true" in run else "theta_t"),
        ("u", "u"),
        ("sigma", "sigma"),
    ):
        a = run[key_run][:n]
        b = (tr.tip_true if k == "theta_t" else cols[k])[:n]
        ok = np.isfinite(a)
        if ok.any():
            i = int(np.argmax(np.abs(a[ok] - b[ok])))
            diff[f"max_abs_diff_{k}"] = float(np.abs(a[ok] - b[ok])[i])
            diff[f"at_t_{k}"] = float(run["t"][:n][ok][i])
    return cols, diff


def _clean(o):
    if isinstance(o, dict):
        return {k: _clean(v) for k, v in o.items()}
    if isinstance(o, float) and not math.isfinite(o):
        return None if math.isnan(o) else ("inf" if o > 0 else "-inf")
    return o


# ----------------------------------------------------------------------------
# CLI
# ----------------------------------------------------------------------------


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
    )
    if a.json:
        print(json.dumps(counts))
    return 0


def cmd_report(a: argparse.Namespace) -> int:
    m = report(
        a.bag,
        a.out,
        overlay=a.overlay,
        controller=a.controller,
        plant=a.plant,
        scenario=a.scenario,
    )
    print(json.dumps(_clean(m)))
    return 0


def add_subcommands(sub) -> None:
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
    p.add_argument("--json", action="store_true", help="print the counts per topic as JSON")
    p.add_argument("--quiet", action="store_true")
    p.set_defaults(func=cmd_record)

    p = sub.add_parser("report", help="the paper's figures and metrics.json from a bag")
    p.add_argument("bag")
    p.add_argument("--out", required=True)
    p.add_argument(
        "--overlay",
        action="store_true",
        help="overlay the offline simulation of the same scenario and state the largest "
        "difference",
    )
    p.add_argument("--controller", help="fo_smc parameters file for the overlay")
    p.add_argument("--plant", help="plant_sim parameters file for the overlay")
    p.add_argument("--scenario", choices=("regulation", "tracking", "step", "ramp"))
    p.set_defaults(func=cmd_report)
