"""flexlink record / report on real closed-loop runs, and bad bags."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import time
from pathlib import Path

import numpy as np
import pytest

pytestmark = pytest.mark.ros  # node processes (make test-fast leaves them out)

pytest.importorskip("rclpy")

from rosutil import (
    CONFIG,
    FLEXLINK,
    Proc,
    new_domain_id,
    node_cmd,
    processes,
    ros_env,
    start_recorder,
)

ROOT = Path(__file__).resolve().parents[2]


def flexlink(*args, env=None, timeout=300):
    env = env or ros_env(new_domain_id())
    return subprocess.run(
        [*FLEXLINK, *args], capture_output=True, text=True, env=env, timeout=timeout
    )


def _closed_loop_with_recorder(
    tmp_path, *, timing, duration, storage="mcap", stop_recorder_after=None, ctrl_over=None
):
    dom = new_domain_id()
    env = ros_env(dom)
    bag = tmp_path / "bag"
    stats = tmp_path / "stats.json"
    ctrl_over = dict(ctrl_over or {})
    if timing == "lockstep":
        ctrl_over["use_sim_time"] = "true"  # the watchdog follows simulated time
    with processes(
        (
            "ctrl",
            node_cmd("flexlink_control.nodes.fo_smc", CONFIG / "fo_smc.yaml", overrides=ctrl_over),
        ),
        domain_id=dom,
        tmp=tmp_path,
    ) as procs:
        rec = start_recorder(
            bag,
            env,
            tmp_path / "record.log",
            *("--storage", storage, "--json"),
            *("--wait-publishers", "/fo_smc/signals", "/effort_controller/commands"),
        )
        try:
            plant = Proc(
                node_cmd(
                    "flexlink_sim.node",
                    CONFIG / "plant_sim.yaml",
                    overrides={
                        "timing": timing,
                        "duration": duration,
                        "stats_file": stats,
                        "min_subscribers": 2,
                        "wait_for_controller": 30.0,
                    },
                ),
                env,
                tmp_path / "plant.log",
            )
            if stop_recorder_after is not None:
                # from the run's start: plant_sim waits for its peers first, and on a loaded
                # machine its start-up alone can take seconds
                t_end = time.monotonic() + 60
                while "running realtime" not in plant.output():
                    assert time.monotonic() < t_end and plant.p.poll() is None, plant.output()
                    time.sleep(0.05)
                time.sleep(stop_recorder_after)
                assert rec.stop(signal.SIGTERM) == 0, rec.output()
            assert plant.wait(duration * 20 + 60) == 0, plant.output()
            plant.stop()
            assert (
                procs["ctrl"].stop() == 0
            )  # the controller stops publishing before the recorder stops
            time.sleep(1.0)  # let the recorder drain
        finally:
            rec.stop(signal.SIGINT)
        return bag, json.loads(stats.read_text()), rec.output(), procs["ctrl"].output()


def test_lockstep_bag_matches_offline_and_sqlite3(tmp_path):
    """The recorder reads the running nodes' parameters into the bag's metadata and the report
    uses them: fo_smc runs to another target than its file's (0.7 rad), and the overlay without
    --controller reproduces the run to 1e-9 only with the parameters that ran."""
    bag, st, log, _ = _closed_loop_with_recorder(
        tmp_path,
        timing="lockstep",
        duration=2.0,
        storage="sqlite3",
        ctrl_over={"reference.target": 0.7},
    )
    from flexlink_control.core.params import load_params_file
    from flexlink_control.io.bagreport import recorded_parameters

    rec = recorded_parameters(bag)
    assert rec["/fo_smc"]["reference.target"] == 0.7 and "/plant_sim" in rec, sorted(rec)
    shipped = load_params_file(CONFIG / "fo_smc.yaml", "fo_smc")
    assert rec["/fo_smc"]["observer.N"] == pytest.approx(shipped["observer.N"])
    counts = json.loads(log.strip().splitlines()[-1])
    assert counts["/joint_states"] == st["measurements"] == 2001
    from flexlink_control.io.bagreport import recorded_losses

    losses = recorded_losses(bag)  # for the tools that read the bag (identify names a gap)
    assert losses["lost"]["/joint_states"] == 0 and losses["stored"]["/joint_states"] == 2001
    # one step per measurement, in batches of signals_batch (10) samples, every one kept
    assert counts["/fo_smc/signals"] == 201
    from flexlink_control.io.bagreport import read_run

    run = read_run(bag)
    assert run["t"].size == 2001 and np.all(np.diff(run["t"]) > 0)
    assert "storage_identifier: sqlite3" in (bag / "metadata.yaml").read_text()
    r = flexlink(
        "report", str(bag), "--out", str(tmp_path / "rep"), "--overlay", "--scenario", "regulation"
    )
    assert r.returncode == 0, r.stderr
    m = json.loads((tmp_path / "rep" / "metrics.json").read_text())
    d = m["offline_comparison"]
    assert d["max_abs_diff_theta_t"] < 1e-9 and d["max_abs_diff_u"] < 1e-9, d
    assert m["parameters"]["controller"].startswith("recorded from /fo_smc"), m["parameters"]
    # judged by the measured tip too (plant_sim's is noise-free here: the same), and per move
    assert m["tip_source"] == "ground truth" and m["moves_tip_source"] == "measured theta_t"
    assert m["measured_tip"]["settling_time_1mrad"] == m["settling_time_1mrad"]
    (mv,) = m["moves"]  # a regulation: one move, to the target, from the start
    assert mv["goal_rad"] == pytest.approx(0.7) and mv["started_at"] == pytest.approx(0.0)
    assert mv["settling_time_s"] == pytest.approx(m["settling_time_target_1mrad"], abs=1e-9)
    from flexlink_control.io.bagreport import read_run

    assert read_run(bag)["theta_d"][-1] == pytest.approx(0.7)  # the target that ran
    # the same bag animated (ground truth: the cubic link) and as one self-contained HTML report
    from PIL import Image

    gif = tmp_path / "beam.gif"
    r = flexlink("animate", str(bag), "--out", str(gif), "--fps", "10")
    assert r.returncode == 0, r.stderr
    info = json.loads(r.stdout)
    assert info["shape"].startswith("ground truth") and Image.open(gif).n_frames == 21  # 2 s
    r = flexlink(
        "report", str(bag), "--out", str(tmp_path / "rep2"), "--html", "--embed", str(gif)
    )
    assert r.returncode == 0, r.stderr
    _check_html(tmp_path / "rep2" / "report.html", figures=4)
    html = (tmp_path / "rep2" / "report.html").read_text()
    assert "recorded from /fo_smc" in html and "recorded from /plant_sim" in html
    assert (tmp_path / "rep2" / "fo_smc.recorded.yaml").is_file()
    # both files given: the recorded parameters are not needed, and not written
    files = ["--controller", str(CONFIG / "fo_smc.yaml")]
    files += ["--plant", str(CONFIG / "plant_sim.yaml")]
    r = flexlink("report", str(bag), "--out", str(tmp_path / "rep3"), *files)
    assert r.returncode == 0, r.stderr
    assert not list((tmp_path / "rep3").glob("*.recorded.yaml"))
    m = json.loads((tmp_path / "rep3" / "metrics.json").read_text())
    assert m["parameters"]["controller"] == str(CONFIG / "fo_smc.yaml")


def _check_html(path, figures):
    import base64
    from html.parser import HTMLParser

    class P(HTMLParser):
        def __init__(self):
            super().__init__()
            self.imgs, self.tables, self.stack = [], 0, []

        def handle_starttag(self, tag, attrs):
            if tag not in ("img", "meta", "br", "hr", "link"):  # void elements have no end tag
                self.stack.append(tag)
            if tag == "img":
                self.imgs.append(dict(attrs)["src"])
            self.tables += tag == "table"

        def handle_endtag(self, tag):
            assert self.stack and self.stack.pop() == tag, tag  # well nested

    text = path.read_text()
    p = P()
    p.feed(text)
    assert p.stack == []
    assert len(p.imgs) == figures
    for src in p.imgs:  # embedded, not linked
        head, data = src.split(",", 1)
        raw = base64.b64decode(data)
        assert raw[:4] in (b"\x89PNG", b"GIF8"), head
    assert p.tables >= 5  # metrics, timing, two parameter tables, package
    assert "settling_time_1mrad" in text and "commit" in text


def test_sigterm_leaves_valid_bag(tmp_path):
    from rosbags.highlevel import AnyReader

    bag, st, _, _ = _closed_loop_with_recorder(
        tmp_path, timing="realtime", duration=8.0, stop_recorder_after=3.0
    )
    with AnyReader([bag]) as reader:
        n = sum(1 for _ in reader.messages())
        assert n == reader.message_count > 1000
        assert n < 4 * st["measurements"]  # stopped before the end of the run


def test_bad_bags_one_line_errors(tmp_path):
    from rosbags.rosbag2 import StoragePlugin, Writer
    from rosbags.typesys import Stores, get_typestore

    cases = []
    cases.append((tmp_path / "missing", "no bag at"))
    empty = tmp_path / "emptydir"
    empty.mkdir()
    cases.append((empty, "metadata.yaml is missing"))
    corrupt = tmp_path / "corrupt"
    corrupt.mkdir()
    (corrupt / "metadata.yaml").write_text("rosbag2_bagfile_information: [garbage\n")
    cases.append((corrupt, "cannot read bag"))
    ts = get_typestore(Stores.ROS2_KILTED)
    other = tmp_path / "other"
    with Writer(other, version=9, storage_plugin=StoragePlugin.MCAP) as w:
        c = w.add_connection("/foo", "std_msgs/msg/Float64MultiArray", typestore=ts)
        msg = ts.types["std_msgs/msg/Float64MultiArray"](
            layout=ts.types["std_msgs/msg/MultiArrayLayout"](dim=[], data_offset=0),
            data=__import__("numpy").array([1.0]),
        )
        w.write(c, 1, ts.serialize_cdr(msg, "std_msgs/msg/Float64MultiArray"))
    cases.append((other, "lacks topic(s) /joint_states, /fo_smc/signals"))
    nomsg = tmp_path / "nomsg"
    with Writer(nomsg, version=9, storage_plugin=StoragePlugin.MCAP) as w:
        w.add_connection("/joint_states", "sensor_msgs/msg/JointState", typestore=ts)
        w.add_connection("/fo_smc/signals", "sensor_msgs/msg/JointState", typestore=ts)
    cases.append((nomsg, "holds no messages"))
    for path, msg in cases:
        r = flexlink("report", str(path), "--out", str(tmp_path / "o"))
        assert r.returncode == 2, (path, r.stderr)
        assert msg in r.stderr, (path, r.stderr)
        assert "Traceback" not in r.stderr and len(r.stderr.strip().splitlines()) == 1, r.stderr


def test_record_waits_for_a_listed_topic_and_records_it_from_when_it_appears(tmp_path):
    """As ros2 bag record: a recorder started before the node that publishes a listed topic
    (the page starts it before excite) records that topic from the moment it appears."""
    import rclpy
    from std_msgs.msg import Float64MultiArray

    dom = new_domain_id()
    env = ros_env(dom)
    bag = tmp_path / "bag"
    ready = tmp_path / "ready"
    rec = Proc(
        [*FLEXLINK, "record", "--out", str(bag), "--topics", "/late/signals", "--duration", "6"]
        + ["--json", "--ready-file", str(ready)],
        env,
        tmp_path / "record.log",
    )
    # the recorder is up and waiting (under load its start took more than 2.5 s once in CI, and
    # the topic was then there before it looked)
    t_end = time.monotonic() + 60
    while not ready.exists() and rec.p.poll() is None and time.monotonic() < t_end:
        time.sleep(0.05)
    assert ready.exists() and rec.p.poll() is None, rec.output()
    ctx = rclpy.Context()
    rclpy.init(context=ctx, domain_id=dom)
    try:
        node = rclpy.create_node("late_publisher", context=ctx)
        pub = node.create_publisher(Float64MultiArray, "/late/signals", 10)
        t_end = time.monotonic() + 10
        while pub.get_subscription_count() < 1 and time.monotonic() < t_end:
            time.sleep(0.05)
        assert pub.get_subscription_count() >= 1
        time.sleep(0.3)
        for i in range(20):
            pub.publish(Float64MultiArray(data=[float(i)]))
            time.sleep(0.01)
        node.destroy_node()
    finally:
        rclpy.shutdown(context=ctx)
    assert rec.wait(30) == 0, rec.output()
    out = rec.output()
    assert json.loads(out.strip().splitlines()[-1]) == {"/late/signals": 20}, out
    assert "recording /late/signals (std_msgs/msg/Float64MultiArray) from now on" in out


def test_record_topic_timeout_is_a_one_line_error(tmp_path):
    r = flexlink(
        "record", "--out", str(tmp_path / "bag"), "--topics", "/never/there",
        "--topic-timeout", "1", "--duration", "10",
    )  # fmt: skip
    assert r.returncode == 2, r.stderr
    assert "/never/there did not appear within 1 s" in r.stderr.strip().splitlines()[-1]


def test_record_nice_lowers_the_recorders_priority_and_refuses_nonsense(tmp_path):
    """--nice N: the recorder runs N steps nicer (its threads inherit it); out of 1..19 it is a
    one-line error."""
    r = flexlink("record", "--out", str(tmp_path / "bad"), "--nice", "25")
    assert r.returncode == 2, r.stderr
    assert "--nice must be in 1..19" in r.stderr.strip().splitlines()[-1]
    env = ros_env(new_domain_id())
    rec = start_recorder(tmp_path / "bag", env, tmp_path / "record.log", "--nice", "7")
    try:  # the recorder is the interpreter itself (python -m flexlink_control.cli record)
        own = os.getpriority(os.PRIO_PROCESS, 0)
        assert os.getpriority(os.PRIO_PROCESS, rec.p.pid) == min(own + 7, 19)
    finally:
        rec.stop(signal.SIGINT)


def test_recorded_parameters_not_set_are_left_to_their_defaults(tmp_path):
    """A node given an empty list in its parameters file (a tuned design's observer.G: []) holds
    that parameter untyped, and its parameter service reports it not set (None): the recorded
    file leaves it out, so the report loads it (it refused: 'observer.G must be of type
    double_array; got None')."""
    import yaml

    from flexlink_control.core.params import load_params_file
    from flexlink_control.io.bagrecord import PARAMETERS_KEY
    from flexlink_control.io.bagreport import recorded_parameter_files
    from flexlink_control.sim.loader import controller_params

    shipped = load_params_file(CONFIG / "fo_smc.yaml", "fo_smc")
    rec = {"/fo_smc": {**shipped, "observer.G": None, "use_sim_time": False}}
    bag = tmp_path / "bag"
    bag.mkdir()
    meta = {"rosbag2_bagfile_information": {"custom_data": {PARAMETERS_KEY: json.dumps(rec)}}}
    (bag / "metadata.yaml").write_text(yaml.safe_dump(meta))
    files = recorded_parameter_files(bag, tmp_path / "out")
    f, node = files["fo_smc"]
    assert node == "/fo_smc" and "plant_sim" not in files
    p = controller_params(f)
    assert p["observer.N"] == shipped["observer.N"] and "observer.G" not in p
    from flexlink_control.core.assembly import build_design

    assert build_design(p).verification.failures() == []  # what the report's overlay builds
