"""Mistaken setups, with the nodes as processes: a second source on /joint_states, other drivers'
joints, a restarted driver, every bad parameter at start-up and at run time, a dead controller."""

from __future__ import annotations

import contextlib
import json
import math
import signal
import time

import numpy as np
import pytest

rclpy = pytest.importorskip("rclpy")

from diagnostic_msgs.msg import DiagnosticArray  # noqa: E402
from rcl_interfaces.msg import Parameter as ParameterMsg  # noqa: E402
from rcl_interfaces.msg import ParameterType, ParameterValue
from rcl_interfaces.srv import GetParameters, SetParameters  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402
from std_msgs.msg import Float64MultiArray  # noqa: E402

from flexlink_control.core.errors import ConfigError  # noqa: E402
from flexlink_control.core.parameters.schema import (  # noqa: E402
    FO_SMC_NODE_PARAMS,
    FO_SMC_PARAMS,
    PLANT_NODE_PARAMS,
    PLANT_PARAMS,
)
from flexlink_control.nodes.common import LOOP_QOS  # noqa: E402

from paramcases import bad_values  # noqa: E402
from rosutil import (  # noqa: E402
    CONFIG,
    Probe,
    Proc,
    new_domain_id,
    node_cmd,
    processes,
    realtime_capable,
    ros_env,
)
from scripted import CTRL, PLANT, SCRIPTED, Driver, expected_commands, restarted_plant  # noqa: E402

PAPER_PHI_TIP = [0.3214, -1.6407, 2.4586, -2.3010, 2.1568]  # paper Table 1, the plant's truth


def final_tip(stats_file) -> float:
    x = np.array(json.loads(stats_file.read_text())["final_state"])
    return float(x[0] + np.dot(PAPER_PHI_TIP, x[1:6]))


def conflicts(drv) -> list[str]:
    return [
        m.status[0].message
        for m in drv.msgs["diag"]
        if m.status[0].level == bytes([2]) and "conflict" in m.status[0].message
    ]


# ------------------------------------------------------------------ one source of measurements
def initial_tip(plant_file=CONFIG / "plant_sim.yaml") -> float:
    from flexlink_control.sim.loader import Setup

    s = Setup.from_files(CONFIG / "fo_smc.yaml", plant_file)
    return float(s.plant.ss.C[1] @ s.plant.x)


def _stale_beside_real(tmp_path, ctrl_over: dict, *, stale_first: bool, duration=5.0):
    """plant_sim (lockstep) and fo_smc, with a stale simulator publishing hub/tip = [0, 0] at
    1 kHz from this test's node ``/probe``: publishing before the nodes start (``stale_first``,
    as a simulator left running is), or from the 300th command on. Returns (final tip, ctrl
    log, probe)."""
    dom = new_domain_id()
    stats = tmp_path / "plant.json"
    plant = node_cmd(
        PLANT,
        CONFIG / "plant_sim.yaml",
        overrides={"duration": duration, "stats_file": stats, "timing": "lockstep"},
    )
    ctrl = node_cmd(CTRL, CONFIG / "fo_smc.yaml", overrides={"use_sim_time": "true", **ctrl_over})
    drv = Probe(
        dom,
        {
            "cmd": (Float64MultiArray, "/effort_controller/commands"),
            "diag": (DiagnosticArray, "/diagnostics"),
        },
    )
    m = JointState(name=["hub", "tip"], position=[0.0, 0.0])
    k = 0
    stale = None

    def stream_until(cond, timeout):
        nonlocal k
        t_next, t_end = time.perf_counter(), time.monotonic() + timeout
        while not cond() and time.monotonic() < t_end:
            if stale is not None:
                k += 1
                m.header.stamp.sec, m.header.stamp.nanosec = divmod(k * 1_000_000, 10**9)
                stale.publish(m)
            t_next += 1e-3
            drv.ex.spin_once(timeout_sec=max(0.0, t_next - time.perf_counter()))

    try:
        if stale_first:
            stale = drv.node.create_publisher(JointState, "/joint_states", LOOP_QOS)
            stream_until(lambda: False, 2.0)
        with contextlib.ExitStack() as stack:
            first, then = (("plant", plant), ("ctrl", ctrl))[:: 1 if stale_first else -1]
            procs = stack.enter_context(processes(first, domain_id=dom, tmp=tmp_path))
            if stale_first:
                # the arm's driver is up before fo_smc starts listening (else fo_smc hears one
                # source only, the stale one, and locks to it: what source_node is for)
                stream_until(lambda: drv.node.count_publishers("/joint_states") >= 2, 60)
                assert drv.node.count_publishers("/joint_states") >= 2, procs["plant"].output()
            else:
                # the probe hears fo_smc's commands before the lockstep run starts: on a fast
                # machine the whole run took 2 s, less than the probe's discovery once
                topic = "/effort_controller/commands"
                stream_until(lambda: drv.node.count_publishers(topic) >= 1, 60)
                assert drv.node.count_publishers(topic) >= 1, procs["ctrl"].output()
            procs = {
                **procs,
                **stack.enter_context(processes(then, domain_id=dom, tmp=tmp_path)),
            }
            if not stale_first:
                stream_until(lambda: len(drv.msgs["cmd"]) > 300, 60)
                assert len(drv.msgs["cmd"]) > 300, procs["ctrl"].output()
                stale = drv.node.create_publisher(JointState, "/joint_states", LOOP_QOS)
            stream_until(lambda: procs["plant"].p.poll() is not None, 120)
            assert procs["plant"].wait(60) == 0, procs["plant"].output()
            drv.spin_until(lambda: False, 1.2)
            out = procs["ctrl"].output()
    finally:
        drv.close()
    assert k > 100, "the stale source published"
    return final_tip(stats), out, drv


def _errors(drv) -> list[str]:
    return [m.status[0].message for m in drv.msgs["diag"] if m.status[0].level == bytes([2])]


# DDS discovery of this test's own participant can lag by seconds on a loaded 2-core
# machine (seen in full-suite runs, never alone): the scenario is re-run, not loosened.
@pytest.mark.flaky(reruns=2)
def test_stale_source_already_publishing_is_refused(tmp_path):
    """Issue 26's scenario: a stale simulator publishes [0, 0] before fo_smc activates. fo_smc
    does not guess: it commands the safe torque, says why on /diagnostics naming both nodes,
    and the real arm does not move beyond 0.05 rad from its start."""
    # listening 3 s: discovery between fo_smc and plant_sim took 1.5 s on this 2-core machine
    # with both cores busy, and a source fo_smc has not discovered cannot be heard (a stale
    # simulator alone for the whole listening is locked to: what source_node is for)
    tip, out, drv = _stale_beside_real(
        tmp_path,
        {"measurement.source_node": "''", "measurement.listen_time": 3.0},
        stale_first=True,
        duration=3.0,
    )
    assert abs(tip - initial_tip()) < 0.05, (tip, initial_tip(), out)
    errors = _errors(drv)
    # both publishers by node name (the middleware may name a new participant's node late)
    assert any(
        ("2 publishers" in e or "2 sources" in e)
        and "/probe" in e
        and ("/plant_sim" in e or "not yet identified" in e)
        and "refusing to guess" in e
        for e in errors
    ), (errors[:3], out)
    assert all(abs(c.data[0]) == 0.0 for c in drv.msgs["cmd"]), "commanded on a guess"


# DDS discovery of this test's own participant can lag by seconds on a loaded 2-core
# machine (seen in full-suite runs, never alone): the scenario is re-run, not loosened.
@pytest.mark.flaky(reruns=2)
def test_named_source_settles_beside_a_stale_one(tmp_path):
    """The same, with measurement.source_node: plant_sim: the lock goes to plant_sim's
    publisher only and the arm settles at pi/4 within 1 mrad."""
    tip, out, drv = _stale_beside_real(
        tmp_path, {"measurement.source_node": "plant_sim"}, stale_first=True
    )
    assert abs(tip - math.pi / 4) < 1e-3, (tip, out)
    assert "locked to /plant_sim" in out
    # ignored, by name once the graph names it (the graph may lag the data)
    assert (
        "/probe sends the joints on /joint_states; ignored" in out
        or "is not in the graph yet" in out
    ), out


# DDS discovery of this test's own participant can lag by seconds on a loaded 2-core
# machine (seen in full-suite runs, never alone): the scenario is re-run, not loosened.
@pytest.mark.flaky(reruns=2)
def test_second_source_while_running_is_a_controlled_stop(tmp_path):
    """A second source of the joints appears while fo_smc drives the arm (none named): the
    controlled stop brakes the arm to rest on the model; /diagnostics says why."""
    tip, out, drv = _stale_beside_real(
        tmp_path, {"measurement.source_node": "''"}, stale_first=False, duration=4.0
    )
    errors = _errors(drv)
    assert any("controlled stop: measurement conflict" in e for e in errors), errors[:3]
    assert "a second source of the joints: /probe" in out, out
    # at rest by the end: the last commands are the safe torque
    assert drv.msgs["cmd"][-1].data[0] == 0.0


# DDS discovery of this test's own participant can lag by seconds on a loaded 2-core
# machine (seen in full-suite runs, never alone): the scenario is re-run, not loosened.
@pytest.mark.flaky(reruns=2)
def test_named_source_ignores_a_second_one_while_running(tmp_path):
    tip, out, drv = _stale_beside_real(
        tmp_path, {"measurement.source_node": "plant_sim"}, stale_first=False
    )
    assert abs(tip - math.pi / 4) < 1e-3, (tip, out)
    assert not any("controlled stop" in e for e in _errors(drv))


# DDS discovery of this test's own participant can lag by seconds on a loaded 2-core
# machine (seen in full-suite runs, never alone): the scenario is re-run, not loosened.
@pytest.mark.flaky(reruns=2)
def test_a_second_controller_on_the_command_topic_is_a_controlled_stop(tmp_path):
    """Another node starts publishing on fo_smc's command topic while fo_smc drives the arm
    (two controllers on one arm): a controlled stop, /diagnostics and the log name the other
    node, and the arm is brought to rest."""
    dom = new_domain_id()
    stats = tmp_path / "plant.json"
    plant = node_cmd(
        PLANT,
        CONFIG / "plant_sim.yaml",
        overrides={"duration": 4.0, "stats_file": stats, "timing": "lockstep"},
    )
    ctrl = node_cmd(CTRL, CONFIG / "fo_smc.yaml", overrides={"use_sim_time": "true"})
    drv = Probe(
        dom,
        {
            "cmd": (Float64MultiArray, "/effort_controller/commands"),
            "diag": (DiagnosticArray, "/diagnostics"),
        },
    )
    try:
        with contextlib.ExitStack() as stack:
            procs = stack.enter_context(processes(("ctrl", ctrl), domain_id=dom, tmp=tmp_path))
            # the probe hears fo_smc's commands before the lockstep run starts (it can be over
            # in 2 s on a fast machine, less than the probe's discovery once)
            topic = "/effort_controller/commands"
            drv.spin_until(lambda: drv.node.count_publishers(topic) >= 1, 60)
            procs |= stack.enter_context(processes(("plant", plant), domain_id=dom, tmp=tmp_path))
            drv.spin_until(lambda: len(drv.msgs["cmd"]) > 300, 60)
            assert len(drv.msgs["cmd"]) > 300, procs["ctrl"].output()
            rival = drv.node.create_publisher(
                Float64MultiArray, "/effort_controller/commands", LOOP_QOS
            )
            drv.spin_until(lambda: procs["plant"].p.poll() is not None, 120)
            assert procs["plant"].wait(60) == 0, procs["plant"].output()
            drv.spin_until(lambda: False, 1.0)
            out = procs["ctrl"].output()
    finally:
        drv.close()
    assert rival is not None
    assert "command conflict: /probe also commands the joints" in out, out[-2000:]
    errors = _errors(drv)
    assert any("controlled stop: command conflict" in e for e in errors), errors[:3]
    assert drv.msgs["cmd"][-1].data[0] == 0.0


# ------------------------------------------------------------------ unknown parameters
@pytest.mark.parametrize(
    "module, file, name, value, suggestion",
    [
        (CTRL, "fo_smc.yaml", "safety.tip_limts", "[-0.1,0.1]", "safety.tip_limits"),
        (CTRL, "fo_smc.yaml", "surface.kk2", "0.1", "surface.k2"),
        (PLANT, "plant_sim.yaml", "model.lenght", "1.0", "model.length"),
        ("flexlink_control.nodes.excite", "excite.yaml", "excite.amplitud", "0.1", None),
    ],
)
def test_unknown_parameter_refused_with_the_closest_name(
    tmp_path, module, file, name, value, suggestion
):
    """A typo in a parameters file (here given with -p, the same overrides) is a [FATAL] line
    naming it and the closest known name, exit 1: the offline tools' rule."""
    from flexlink_control.core.parameters.schema import EXCITE_PARAMS
    from flexlink_control.core.params import unknown_parameter

    if suggestion is None:
        known = [s.name for s in EXCITE_PARAMS + FO_SMC_NODE_PARAMS]
        suggestion = str(unknown_parameter(name, known)).split("did you mean ")[1].rstrip("?)")
        assert suggestion == "excite.amplitude"
    f = tmp_path / "typo.yaml"
    f.write_text((CONFIG / file).read_text())
    cmd = node_cmd(module, f, overrides={name: value})
    with processes(("node", cmd), domain_id=new_domain_id(), tmp=tmp_path) as procs:
        code = procs["node"].wait(60)
        out = procs["node"].output()
    assert code == 1, out
    fatal = [ln for ln in out.splitlines() if "[FATAL]" in ln]
    assert len(fatal) == 1, out
    assert f"unknown parameter '{name}' (did you mean {suggestion}?)" in fatal[0], fatal[0]


def test_typo_in_the_file_itself_refused(tmp_path):
    """issue 26's own example: ``safety.tip_limts`` written in fo_smc's file."""
    f = tmp_path / "fo_smc.yaml"
    f.write_text(
        (CONFIG / "fo_smc.yaml")
        .read_text()
        .replace(
            "  ros__parameters:\n",
            "  ros__parameters:\n    safety:\n      tip_limts: [-0.1, 0.1]\n",
            1,
        )
    )
    assert "tip_limts" in f.read_text()
    with processes(("ctrl", node_cmd(CTRL, f)), domain_id=new_domain_id(), tmp=tmp_path) as p:
        code = p["ctrl"].wait(60)
        out = p["ctrl"].output()
    assert code == 1 and "did you mean safety.tip_limits?" in out, out


def test_file_for_another_node_refused(tmp_path):
    cmd = node_cmd(CTRL, CONFIG / "practice_arm" / "plant_sim.yaml")
    with processes(("ctrl", cmd), domain_id=new_domain_id(), tmp=tmp_path) as procs:
        code = procs["ctrl"].wait(60)
        out = procs["ctrl"].output()
    assert code == 1, out
    fatal = [ln for ln in out.splitlines() if "[FATAL]" in ln]
    assert (
        len(fatal) == 1 and "has no section for node '/fo_smc' (sections: plant_sim)" in fatal[0]
    )
    assert "design verified" not in out


def test_unknown_parameter_refused_at_run_time(tmp_path):
    """set-parameters with a typo: refused with the suggestion, nothing changes."""
    dom = new_domain_id()
    with processes(("ctrl", node_cmd(CTRL, CONFIG / "fo_smc.yaml")), domain_id=dom, tmp=tmp_path):
        drv = Driver(dom)
        try:
            v = ParameterValue(type=ParameterType.PARAMETER_DOUBLE, double_value=0.2)
            req = SetParameters.Request(parameters=[ParameterMsg(name="surface.kk2", value=v)])
            r = drv.call(SetParameters, "/fo_smc/set_parameters", req, timeout=60).results[0]
        finally:
            drv.close()
    assert not r.successful
    assert "unknown parameter 'surface.kk2' (did you mean surface.k2?)" in r.reason, r.reason


def test_other_joints_on_joint_states_ignored(tmp_path):
    """A gripper driver publishes its joints on /joint_states: no extra commands, no rejections."""
    dom = new_domain_id()
    over = {"safety.watchdog_periods": 50, **SCRIPTED}
    with processes(
        ("ctrl", node_cmd(CTRL, CONFIG / "fo_smc.yaml", overrides=over)),
        domain_id=dom,
        tmp=tmp_path,
    ):
        drv = Driver(dom)
        try:
            grip = drv.node.create_publisher(JointState, "/joint_states", LOOP_QOS)
            drv.wait_connected()
            g = JointState(name=["gripper_left", "gripper_right"], position=[0.01, 0.01])
            # The gripper driver runs first: until fo_smc has seen that it sends other joints
            # only, two publishers may carry the arm's and fo_smc would not guess.
            for _ in range(50):
                grip.publish(g)
                drv.ex.spin_once(timeout_sec=0.002)
            drv.spin_until(lambda: False, 0.3)
            t_next = time.perf_counter()
            for _ in range(300):
                grip.publish(g)  # the gripper first, so the lock cannot go to it by order
                drv.send([0.4, 0.4])
                t_next += 1e-3
                drv.ex.spin_once(timeout_sec=max(0.0, t_next - time.perf_counter()))
            assert drv.spin_until(lambda: len(drv.msgs["cmd"]) >= 300, 5)
            drv.spin_until(lambda: False, 1.2)  # a periodic diagnostics message
            v = drv.diag_values()
        finally:
            drv.close()
    # Apart from the watchdog's zeros (after the stream, or during a stall of this test's own
    # Python loop), every command answers one hub/tip measurement: none answers the gripper.
    # The measurements are identical, so the law's sequence is a fresh start's whatever was lost:
    # a controller stalled for longer than its KEEP_LAST(100) queue (50 ms of both streams here)
    # drops the oldest samples by design (test_bags.py); at most 5 % may go that way.
    expected = expected_commands(300, (0.4, 0.4))
    assert 0.0 not in expected
    law = [m.data[0] for m in drv.msgs["cmd"] if m.data[0] != 0.0]
    assert 0.95 * 300 <= len(law) <= 300, len(law)
    np.testing.assert_allclose(law, expected[: len(law)], rtol=0, atol=1e-12)
    assert v["steps"] == str(len(law))
    assert all(v[k] == "0" for k in v if k.startswith("rejected_")), v


def test_restarted_driver_moves_the_lock(tmp_path):
    """The simulator dies, a new one (a new publisher) starts: the lock moves, control resumes."""
    realtime_capable()
    dom = new_domain_id()
    env = ros_env(dom)
    with processes(
        ("ctrl", node_cmd(CTRL, CONFIG / "fo_smc.yaml")), domain_id=dom, tmp=tmp_path
    ) as procs:
        drv = Probe(dom, {"cmd": (Float64MultiArray, "/effort_controller/commands")})
        try:
            p1 = Proc(node_cmd(PLANT, CONFIG / "plant_sim.yaml"), env, tmp_path / "plant1.log")
            p2 = None
            try:
                assert drv.spin_until(lambda: len(drv.msgs["cmd"]) > 1000, 60)
                p1.stop(signal.SIGKILL)
                stats = tmp_path / "plant2.json"
                p2 = restarted_plant(env, tmp_path / "plant2.log", stats)
                # The new publisher's data can arrive before the ROS graph names its node (0.9 s
                # here under load, 2.6 s once in CI): until then the controller refuses to drive.
                assert drv.spin_until(lambda: "lock moved to" in procs["ctrl"].output(), 60), (
                    procs["ctrl"].output()
                )
                assert drv.spin_until(lambda: p2.p.poll() is not None, 60), "plant 2 still runs"
            finally:
                p1.stop(signal.SIGKILL)
                code = p2.stop() if p2 is not None else None  # never left running on a failure
            assert code == 0, p2.output()
            out = procs["ctrl"].output()
        finally:
            drv.close()
    assert "lock moved to" in out, out
    assert abs(final_tip(stats) - math.pi / 4) < 1e-3, out


def test_events_executor_locks_by_publisher_too(tmp_path):
    """Executor 'events' serves only the node's services and timers: the measurements are taken
    by the loop's own wait set, with the publisher GID, so the source lock works as with
    'single' (a second publisher that sends measurements is a conflict, said so)."""
    dom = new_domain_id()
    over = {"executor": "events", "safety.watchdog_periods": 50, **SCRIPTED}
    with processes(
        ("ctrl", node_cmd(CTRL, CONFIG / "fo_smc.yaml", overrides=over)),
        domain_id=dom,
        tmp=tmp_path,
    ) as procs:
        drv = Driver(dom)
        try:
            drv.wait_connected()
            drv.stream(100)
            assert drv.spin_until(lambda: len(drv.msgs["cmd"]) >= 100, 5)
            second = drv.node.create_publisher(JointState, "/joint_states", LOOP_QOS)
            assert drv.spin_until(lambda: drv.node.count_publishers("/joint_states") >= 2, 10)
            drv.stream(300)  # matched on the controller's side meanwhile; the lock holds
            m = JointState()
            m.name = list(drv.names)
            for _ in range(20):  # both publish: the second is another source
                m.header.stamp.sec, m.header.stamp.nanosec = divmod(
                    drv.k * 1_000_000, 1_000_000_000
                )
                m.position = [0.4, 0.4]
                drv.send((0.4, 0.4))
                second.publish(m)
                drv.spin_until(lambda: False, 0.001)
            assert drv.spin_until(lambda: bool(conflicts(drv)), 3), procs["ctrl"].output()
            drv.node.destroy_publisher(second)
        finally:
            drv.close()
    assert "cannot tell them apart" not in procs["ctrl"].output()
    assert "no publisher identity" not in procs["ctrl"].output()


# ------------------------------------------------------------------ every bad parameter
def _writable(schema):
    return [s for s in schema if not s.read_only]


def _startup_cases(schema):
    return [(s, v) for s in schema for v in bad_values(s) if not (isinstance(v, list) and not v)]


@pytest.mark.parametrize("node_kind", ["fo_smc", "plant_sim"])
def test_every_bad_parameter_refused_at_start_up(node_kind):
    """Each bad value, given to a node as it starts, refuses the start with the parameter named."""
    from rclpy.parameter import Parameter

    if node_kind == "fo_smc":
        from flexlink_control.nodes.fo_smc import FoSmcNode as NodeClass

        schema = FO_SMC_PARAMS + FO_SMC_NODE_PARAMS
    else:
        from flexlink_sim.node import PlantSimNode as NodeClass

        schema = PLANT_PARAMS + PLANT_NODE_PARAMS
    ctx = rclpy.Context()
    rclpy.init(context=ctx, domain_id=new_domain_id())
    tried = 0
    try:
        for spec, v in _startup_cases(schema):
            with pytest.raises(ConfigError, match=rf"^parameter {spec.name}\b"):
                node = NodeClass(context=ctx, parameter_overrides=[Parameter(spec.name, value=v)])
                node.destroy_node()
            tried += 1
    finally:
        rclpy.shutdown(context=ctx)
    assert tried > 3 * len(schema)


def test_bad_parameters_file_stops_the_process_with_one_line(tmp_path):
    f = tmp_path / "bad.yaml"
    f.write_text(
        (CONFIG / "fo_smc.yaml").read_text().replace("rate_limit: 0.0", "rate_limit: -1.0")
    )
    assert "rate_limit: -1.0" in f.read_text()
    dom = new_domain_id()
    with processes(("ctrl", node_cmd(CTRL, f)), domain_id=dom, tmp=tmp_path) as procs:
        code = procs["ctrl"].wait(60)
        out = procs["ctrl"].output()
    assert code == 1, out
    fatal = [ln for ln in out.splitlines() if "[FATAL]" in ln]
    assert len(fatal) == 1 and "control.rate_limit = -1.0 is refused" in fatal[0], out


def _value(v) -> ParameterValue:
    pv = ParameterValue()
    if isinstance(v, bool):
        pv.type, pv.bool_value = ParameterType.PARAMETER_BOOL, v
    elif isinstance(v, int):
        pv.type, pv.integer_value = ParameterType.PARAMETER_INTEGER, v
    elif isinstance(v, float):
        pv.type, pv.double_value = ParameterType.PARAMETER_DOUBLE, v
    elif isinstance(v, str):
        pv.type, pv.string_value = ParameterType.PARAMETER_STRING, v
    elif all(isinstance(x, str) for x in v):
        pv.type, pv.string_array_value = ParameterType.PARAMETER_STRING_ARRAY, list(v)
    else:
        pv.type, pv.double_array_value = (
            ParameterType.PARAMETER_DOUBLE_ARRAY,
            [float(x) for x in v],
        )
    return pv


def _as_python(pv: ParameterValue):
    return {
        ParameterType.PARAMETER_DOUBLE: lambda: pv.double_value,
        ParameterType.PARAMETER_INTEGER: lambda: pv.integer_value,
        ParameterType.PARAMETER_STRING: lambda: pv.string_value,
        ParameterType.PARAMETER_BOOL: lambda: pv.bool_value,
        ParameterType.PARAMETER_DOUBLE_ARRAY: lambda: list(pv.double_array_value),
        ParameterType.PARAMETER_STRING_ARRAY: lambda: list(pv.string_array_value),
    }[pv.type]()


def test_every_bad_parameter_refused_at_run_time(tmp_path):
    """Each bad value of each writable parameter: refused with a reason naming it; nothing changes;
    the commands afterwards are exactly those of the unchanged design, finite and within u_max."""
    dom = new_domain_id()
    writable = _writable(FO_SMC_PARAMS + FO_SMC_NODE_PARAMS)
    cases = [
        (s, v) for s in writable for v in bad_values(s) if not (isinstance(v, list) and not v)
    ]
    # wrong lengths the design refuses (the schema cannot know v or n)
    cases += [
        (s, s.default[:-1])
        for s in writable
        if s.name in ("observer.N", "observer.L", "surface.gamma")
    ]
    with processes(
        (
            "ctrl",
            node_cmd(
                CTRL,
                CONFIG / "fo_smc.yaml",
                # 200 ms: no false trip from a stall of this test's own Python driver while it
                # streams (a 50 ms watchdog tripped once at sample 98 in a fresh-clone run here)
                overrides={"safety.watchdog_periods": 200, **SCRIPTED},
            ),
        ),
        domain_id=dom,
        tmp=tmp_path,
    ):
        drv = Driver(dom)
        try:
            set_cli = drv.node.create_client(SetParameters, "/fo_smc/set_parameters")
            get_cli = drv.node.create_client(GetParameters, "/fo_smc/get_parameters")
            assert set_cli.wait_for_service(timeout_sec=60) and get_cli.wait_for_service(
                timeout_sec=10
            )
            drv.spin_until(lambda: False, 0.5)  # let the response writers match (rmw_fastrtps#390)

            def call(cli, req):
                for _ in range(3):
                    fut = cli.call_async(req)
                    if drv.spin_until(fut.done, 5):
                        return fut.result()
                raise AssertionError("no response")

            names = [s.name for s in writable]
            before = [
                _as_python(v) for v in call(get_cli, GetParameters.Request(names=names)).values
            ]
            refused = []
            for spec, v in cases:
                r = call(
                    set_cli,
                    SetParameters.Request(
                        parameters=[ParameterMsg(name=spec.name, value=_value(v))]
                    ),
                ).results[0]
                assert not r.successful, (spec.name, v)
                assert spec.name in r.reason, (spec.name, v, r.reason)
                refused.append(spec.name)
            after = [
                _as_python(v) for v in call(get_cli, GetParameters.Request(names=names)).values
            ]
            assert after == before
            drv.wait_connected()
            drv.stream(200)
            assert drv.spin_until(lambda: len(drv.msgs["cmd"]) >= 200, 5)
        finally:
            drv.close()
    assert set(refused) == set(names)
    got = [m.data[0] for m in drv.msgs["cmd"][:200]]
    assert all(math.isfinite(u) and abs(u) <= 0.5 for u in got)
    np.testing.assert_allclose(got, expected_commands(200, (0.4, 0.4)), rtol=0, atol=1e-12)


# ------------------------------------------------------------------ a dead controller
def test_plant_command_timeout_applies_zero_torque(tmp_path):
    """The controller sends 0.3 N m for about 0.5 s and dies: after command_timeout it coasts.
    (This test's own publisher is the controller, at 1 kHz on the wall clock: a stall of the test
    process beyond the 50 ms timeout makes one more episode, which is the plant right too.)"""
    realtime_capable()
    dom = new_domain_id()
    stats = tmp_path / "plant.json"
    over = {
        "duration": 2.0,
        "stats_file": stats,
        "command_timeout": 0.05,
        "initial_state": "[0.0]",
        "wait_for_controller": 30.0,
    }
    with processes(
        ("plant", node_cmd(PLANT, CONFIG / "plant_sim.yaml", overrides=over)),
        domain_id=dom,
        tmp=tmp_path,
    ) as procs:
        pr = Probe(dom, {"js": (JointState, "/joint_states")})
        try:
            pub = pr.node.create_publisher(
                Float64MultiArray, "/effort_controller/commands", LOOP_QOS
            )
            assert pr.spin_until(lambda: len(pr.msgs["js"]) > 0, 60), procs["plant"].output()
            t_end = time.perf_counter() + 0.5
            while time.perf_counter() < t_end:
                pub.publish(Float64MultiArray(data=[0.3]))
                pr.spin_until(lambda: False, 1e-3)
            assert procs["plant"].wait(30) == 0, procs["plant"].output()
            out = procs["plant"].output()
        finally:
            pr.close()
    st = json.loads(stats.read_text())
    assert st["command_timeouts"] >= 1 and st["timed_out_ticks"] > 1000, st
    assert out.count("no command for more than 0.05 s") == st["command_timeouts"]
    J = 0.002 + 0.5 / 3.0  # J0 + rho l^3 / 3 of the plant (Table-1 arm)
    rate = st["final_state"][6]  # theta' of the rigid mode: 0.3 N m for 0.5-0.6 s, then coasting
    assert 0.3 * 0.4 / J < rate < 0.3 * 0.8 / J, (
        rate
    )  # held for the whole 2 s it would be 3.6 rad/s


def _node_in_process(**over):
    from rclpy.parameter import Parameter

    from flexlink_control.nodes.fo_smc import FoSmcNode

    ctx = rclpy.Context()
    rclpy.init(context=ctx, domain_id=new_domain_id())
    node = FoSmcNode(
        context=ctx, parameter_overrides=[Parameter(k, value=v) for k, v in over.items()]
    )
    return ctx, node


def test_a_refused_configure_says_why_never_none():
    """A command topic that is no topic name: configure fails with the parameter named (the
    check ran outside the error handling, and autostart logged 'refusing to start: None')."""
    ctx, node = _node_in_process(command_topic="not a topic!", autostart=False)
    try:
        from rclpy.lifecycle import TransitionCallbackReturn

        assert node.trigger_configure() != TransitionCallbackReturn.SUCCESS
        assert node.config_error and "command_topic" in node.config_error, node.config_error
        assert "None" not in node.config_error
    finally:
        node._stop_thread()
        node.destroy_node()
        rclpy.shutdown(context=ctx)


def test_a_bug_in_configure_is_said_with_its_type(monkeypatch):
    """A configure that raises what no check raises (a bug, here an AttributeError from the
    loop's setup) fails with the error's type and words, not 'refusing to start: None'."""
    from flexlink_control.nodes.fo_smc import FoSmcNode

    def broken(self, *a):
        raise AttributeError("'NoneType' object has no attribute 'dt'")

    monkeypatch.setattr(FoSmcNode, "_configure_loop", broken)
    ctx, node = _node_in_process(autostart=False)
    try:
        from rclpy.lifecycle import TransitionCallbackReturn

        assert node.trigger_configure() != TransitionCallbackReturn.SUCCESS
        assert node.config_error.startswith("AttributeError: 'NoneType' object"), node.config_error
    finally:
        node._stop_thread()
        node.destroy_node()
        rclpy.shutdown(context=ctx)


def test_a_rejected_parameter_change_leaves_nothing_behind():
    """A run-time change that fails verification leaves the arm the node plans with as it was
    (``_arm`` was set before the design was built, so a later goal was planned with the
    rejected configuration)."""
    from rclpy.parameter import Parameter

    ctx, node = _node_in_process(autostart=False)
    try:
        node.trigger_configure()
        arm = node._arm
        N = np.diag([3.0, -20.0, -30.0, -40.0, -50.0]).ravel().tolist()
        r = node.set_parameters([Parameter("observer.N", value=N)])[0]
        assert not r.successful and "condition 1" in r.reason, r.reason
        assert node._arm is arm and node.params["observer.N"] != N
    finally:
        node._stop_thread()
        node.destroy_node()
        rclpy.shutdown(context=ctx)


def test_reference_parameters_are_refused_while_configured_and_taken_at_configure():
    """Issue 36: reference.* were writable at run time and not followed (reference.mode: topic
    accepted, its subscription made only at configure; a larger target met the monitor's
    envelope of the old move). While configured they are refused, saying what to do instead;
    unconfigured, a change is what the next configure uses."""
    from rclpy.parameter import Parameter

    ctx, node = _node_in_process(autostart=False)
    try:
        node.trigger_configure()
        for prm in (
            Parameter("reference.target", value=1.0),
            Parameter("reference.mode", value="topic"),
        ):
            r = node.set_parameters([prm])[0]
            assert not r.successful, prm.name
            assert (
                f"{prm.name} cannot change while configured" in r.reason and "~/goal" in r.reason
            )
        assert node.params["reference.target"] != 1.0
        node.trigger_cleanup()
        r = node.set_parameters([Parameter("reference.target", value=1.0)])[0]
        assert r.successful, r.reason
        node.trigger_configure()
        assert node.params["reference.target"] == 1.0
    finally:
        node._stop_thread()
        node.destroy_node()
        rclpy.shutdown(context=ctx)
