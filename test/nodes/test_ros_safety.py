"""fo_smc against a scripted driver: watchdog, bad measurements, runtime parameters, lifecycle,
the hardware-swap contract, and plant_sim's command checks and faults."""

from __future__ import annotations

import json
import math
import os
import signal
import time

import numpy as np
import pytest

rclpy = pytest.importorskip("rclpy")

from diagnostic_msgs.msg import DiagnosticArray  # noqa: E402
from lifecycle_msgs.msg import Transition  # noqa: E402
from lifecycle_msgs.srv import ChangeState, GetState  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402
from std_msgs.msg import Float64MultiArray  # noqa: E402

from rosutil import (  # noqa: E402
    CONFIG,
    ROOT,
    Probe,
    Proc,
    new_domain_id,
    node_cmd,
    processes,
    realtime_capable,
    relayed_run,
    relayed_run_held,
    ros_env,
)
from scripted import CTRL, PLANT, SCRIPTED, Driver, expected_commands, restarted_plant  # noqa: E402,F401


def _ctrl(**over):
    return node_cmd(CTRL, CONFIG / "fo_smc.yaml", overrides={**SCRIPTED, **over})


def test_watchdog_zero_torque_diagnostics_and_resume(tmp_path):
    dom = new_domain_id()
    # 200 ms: no false trip from a stall of this test's own Python driver while it streams (a
    # 50 ms watchdog tripped once mid-stream in a full run here)
    with processes(
        ("ctrl", _ctrl(**{"safety.watchdog_periods": 200})), domain_id=dom, tmp=tmp_path
    ) as procs:
        drv = Driver(dom)
        try:
            drv.wait_connected()
            drv.stream(300)
            assert drv.spin_until(lambda: len(drv.msgs["cmd"]) >= 300, 5)
            got = [m.data[0] for m in drv.msgs["cmd"][:300]]
            np.testing.assert_allclose(got, expected_commands(300, (0.4, 0.4)), rtol=0, atol=1e-12)
            n0 = len(drv.msgs["cmd"])
            # Silence: within the watchdog time plus a margin the command is zero and /diagnostics
            # says ERROR.
            assert drv.spin_until(
                lambda: drv.last_diag() is not None and drv.last_diag().level == bytes([2]), 2.0
            ), procs["ctrl"].output()
            assert "watchdog" in drv.last_diag().message
            assert len(drv.msgs["cmd"]) > n0 and drv.msgs["cmd"][-1].data[0] == 0.0
            drv.spin_until(
                lambda: False, 0.3
            )  # longer than safety.reinit_after: a restart from rest
            # Measurements return: commanding resumes, the observer was re-initialised.
            n1 = len(drv.msgs["cmd"])
            drv.stream(200, pos=(0.5, 0.5))
            assert drv.spin_until(lambda: drv.last_diag().level == bytes([0]), 3.0)
            v = drv.diag_values()
            assert v["watchdog_trips"] == "1" and v["reinitialisations"] == "1"

            # the observer restarted from the returning measurement: a fresh start, exactly. The
            # measurements are identical, so the sequence is a fresh start's even if a loaded
            # machine made the controller drop some (KEEP_LAST, at most 5 %: test_bags.py).
            def answers():
                return [m.data[0] for m in drv.msgs["cmd"][n1:] if m.data[0] != 0.0]

            drv.spin_until(lambda: len(answers()) >= 200, 3.0)
            got = answers()[:200]
            assert len(got) >= 190, len(got)
            np.testing.assert_allclose(
                got, expected_commands(200, (0.5, 0.5))[: len(got)], rtol=0, atol=1e-12
            )
        finally:
            drv.close()


def test_bad_measurements_rejected_never_nonfinite(tmp_path):
    dom = new_domain_id()
    with processes(("ctrl", _ctrl()), domain_id=dom, tmp=tmp_path):
        drv = Driver(dom)
        try:
            drv.wait_connected()
            drv.stream(50)
            drv.send([0.4, 0.4], stamp_k=drv.k - 1)  # repeated stamp (answered, no step)
            drv.send([0.4, 0.4], stamp_k=3)  # out of order
            drv.send([float("nan"), 0.4])
            drv.send([0.4, float("inf")])
            drv.send([0.4, 0.4], names=["hub", "elbow"])  # tip missing
            drv.send([0.4], names=["hub", "tip"])  # wrong length
            drv.send([1.4, 0.4])  # implausible jump of 1 rad
            drv.stream(50)
            assert drv.spin_until(lambda: len(drv.msgs["cmd"]) >= 107, 5), len(drv.msgs["cmd"])
            drv.spin_until(lambda: False, 1.2)  # a periodic diagnostics message
            v = drv.diag_values()
            assert v["rejected_non_finite"] == "2"
            assert v["rejected_missing_joint"] == "2"
            assert v["rejected_stamp_repeated"] == "1"
            assert v["rejected_stamp_out_of_order"] == "1"
            assert v["rejected_implausible_jump"] == "1"
            assert v["steps"] == "100"
            assert all(math.isfinite(x) for m in drv.msgs["cmd"] for x in m.data)
        finally:
            drv.close()


def test_runtime_parameters_verified(tmp_path):
    dom = new_domain_id()
    with processes(("ctrl", _ctrl()), domain_id=dom, tmp=tmp_path) as procs:
        drv = Driver(dom)
        try:
            drv.wait_connected()
            r = drv.set_param("surface.k1", -5.0)
            assert not r.successful and "surface.k1 = -5.0 is refused" in r.reason
            N = np.diag([3.0, -20.0, -30.0, -40.0, -50.0]).ravel().tolist()
            r = drv.set_param("observer.N", N)
            assert not r.successful and "condition 1 (N Hurwitz) fails" in r.reason
            r = drv.set_param("control.u_max", 5.0)
            assert not r.successful and "read-only" in r.reason.lower()
            r = drv.set_param("surface.k2", 0.002)
            assert r.successful, r.reason
            drv.stream(100)
            assert drv.spin_until(lambda: len(drv.msgs["cmd"]) >= 100, 5)
            assert "parameters changed (surface.k2)" in procs["ctrl"].output()
        finally:
            drv.close()


def test_lifecycle_without_autostart(tmp_path):
    dom = new_domain_id()
    with processes(
        ("ctrl", _ctrl(autostart="false", **{"safety.watchdog_periods": 50})),
        domain_id=dom,
        tmp=tmp_path,
    ):
        drv = Driver(dom)
        try:
            st = drv.call(GetState, "/fo_smc/get_state", GetState.Request(), timeout=60)
            assert st.current_state.label == "unconfigured"
            for tid in (Transition.TRANSITION_CONFIGURE, Transition.TRANSITION_ACTIVATE):
                assert drv.call(
                    ChangeState,
                    "/fo_smc/change_state",
                    ChangeState.Request(transition=Transition(id=tid)),
                ).success
            drv.wait_connected()
            drv.stream(100)
            assert drv.spin_until(lambda: len(drv.msgs["cmd"]) >= 100, 5)
            np.testing.assert_allclose(
                [m.data[0] for m in drv.msgs["cmd"][:100]],
                expected_commands(100, (0.4, 0.4)),
                rtol=0,
                atol=1e-12,
            )
            n = len(drv.msgs["cmd"])
            assert drv.call(
                ChangeState,
                "/fo_smc/change_state",
                ChangeState.Request(transition=Transition(id=Transition.TRANSITION_DEACTIVATE)),
            ).success
            assert drv.spin_until(lambda: len(drv.msgs["cmd"]) > n, 3)
            assert drv.msgs["cmd"][-1].data[0] == 0.0
            m = len(drv.msgs["cmd"])
            drv.stream(50)  # inactive: no commands
            drv.spin_until(lambda: False, 0.3)
            assert len(drv.msgs["cmd"]) == m
        finally:
            drv.close()


def test_lifecycle_configure_fails_for_invalid_design(tmp_path):
    dom = new_domain_id()
    cmd = node_cmd(CTRL, CONFIG / "paper_as_printed.yaml", overrides={"autostart": "false"})
    with processes(("ctrl", cmd), domain_id=dom, tmp=tmp_path):
        drv = Driver(dom)
        try:
            r = drv.call(
                ChangeState,
                "/fo_smc/change_state",
                ChangeState.Request(transition=Transition(id=Transition.TRANSITION_CONFIGURE)),
                timeout=60,
            )
            assert not r.success
            st = drv.call(GetState, "/fo_smc/get_state", GetState.Request())
            assert st.current_state.label == "unconfigured"
            assert drv.spin_until(
                lambda: drv.last_diag() is not None and "condition 2" in drv.last_diag().message, 3
            )
        finally:
            drv.close()


def test_hardware_swap_standin_driver(tmp_path):
    """A ros2_control-like driver: other joint names, 500 Hz, an extra joint, 2-joint commands."""
    dom = new_domain_id()
    stats = tmp_path / "driver.json"
    driver = [
        __import__("sys").executable,
        str(ROOT / "test" / "standin_driver.py"),
        "--rate",
        "500",
        "--duration",
        "4",
        "--stats",
        str(stats),
    ]
    ctrl = _ctrl(
        **{
            "rate_hz": 500.0,
            "joints.hub": "arm_joint",
            "joints.tip": "arm_tip_encoder",
            "joints.command": "[gripper_joint, arm_joint]",
        }
    )
    with processes(("ctrl", ctrl), ("driver", driver), domain_id=dom, tmp=tmp_path) as procs:
        assert procs["driver"].wait(120) == 0, procs["driver"].output() + procs["ctrl"].output()
    st = json.loads(stats.read_text())
    assert st["bad_commands"] == 0 and st["commands"] > 0.95 * st["measurements"]
    assert abs(st["final_tip"] - math.pi / 4) < 1e-3, st
    assert st["max_gripper_command"] == 0.0


def test_plant_rejects_nonfinite_and_clamps(tmp_path):
    dom = new_domain_id()
    stats = tmp_path / "plant.json"
    with processes(
        (
            "plant",
            node_cmd(
                PLANT,
                CONFIG / "plant_sim.yaml",
                overrides={"duration": 2.0, "stats_file": stats, "wait_for_controller": 30.0},
            ),
        ),
        domain_id=dom,
        tmp=tmp_path,
    ) as procs:
        pr = Probe(dom, {"js": (JointState, "/joint_states")})
        try:
            from flexlink_control.nodes.common import LOOP_QOS

            pub = pr.node.create_publisher(
                Float64MultiArray, "/effort_controller/commands", LOOP_QOS
            )
            assert pr.spin_until(lambda: pub.get_subscription_count() > 0, 30)
            for v in ([float("nan")], [float("inf")], [], [7.0], [0.1]):
                pub.publish(Float64MultiArray(data=v))
            pr.spin_until(lambda: False, 0.3)
            assert procs["plant"].wait(30) == 0
        finally:
            pr.close()
    st = json.loads(stats.read_text())
    assert st["rejected_commands"] == 3 and st["clamped_commands"] == 1
    assert all(math.isfinite(x) for x in st["final_state"])


def test_plant_killed_and_restarted(tmp_path):
    """The simulator dies mid-run and comes back: zero torque meanwhile, then control resumes."""
    realtime_capable()
    dom = new_domain_id()
    env = ros_env(dom)
    with processes(("ctrl", _ctrl()), domain_id=dom, tmp=tmp_path) as procs:
        drv = Probe(
            dom,
            {
                "cmd": (Float64MultiArray, "/effort_controller/commands"),
                "diag": (DiagnosticArray, "/diagnostics"),
                "js": (JointState, "/joint_states"),
            },
        )
        try:
            p1 = Proc(node_cmd(PLANT, CONFIG / "plant_sim.yaml"), env, tmp_path / "plant1.log")
            assert drv.spin_until(lambda: len(drv.msgs["cmd"]) > 1500, 60)
            p1.stop(__import__("signal").SIGKILL)
            assert drv.spin_until(
                lambda: drv.msgs["diag"] and drv.msgs["diag"][-1].status[0].level == bytes([2]), 3
            )
            assert drv.msgs["cmd"][-1].data[0] == 0.0
            # (a loaded machine can stall the first simulator past the watchdog before the kill
            # lands: its last messages then bring one "back" of their own; wait for a new one)
            backs = procs["ctrl"].output().count("measurements are back")
            drv.spin_until(lambda: False, 0.2)  # the first plant's last measurements taken
            n0 = len(drv.msgs["js"])
            stats = tmp_path / "plant2.json"
            # both subscribers matched (fo_smc, this probe): judged by the probe alone, a late
            # match of its own subscription missed the start once in CI (the tip settled, its
            # start never seen)
            p2 = restarted_plant(env, tmp_path / "plant2.log", stats, subscribers=2)
            try:
                # the new publisher's data may come before the graph names its node (2.6 s once
                # in CI), and until then nothing is driven: the move's time starts when control
                # resumes
                assert drv.spin_until(
                    lambda: procs["ctrl"].output().count("measurements are back") > backs, 60
                ), procs["ctrl"].output()
                assert drv.spin_until(lambda: p2.p.poll() is not None, 60), "plant 2 still runs"
            finally:
                code = p2.stop()  # never left running on a failure (it would answer later tests)
            assert code == 0, p2.output()
        finally:
            drv.close()
    # the new plant's start (pi/8) was measured, and it ended at the target
    assert min(m.position[1] for m in drv.msgs["js"][n0:]) < math.pi / 4 - 0.1
    st = json.loads(stats.read_text())
    x = np.array(st["final_state"])
    tip = x[0] + np.dot([0.3214, -1.6407, 2.4586, -2.3010, 2.1568], x[1:6])
    assert abs(tip - math.pi / 4) < 1e-3, tip


def test_reference_from_topic(tmp_path):
    dom = new_domain_id()
    with processes(
        ("ctrl", _ctrl(**{"reference.mode": "topic", "safety.watchdog_periods": 50})),
        domain_id=dom,
        tmp=tmp_path,
    ):
        drv = Driver(dom)
        try:
            ref_pub = drv.node.create_publisher(Float64MultiArray, "/fo_smc/reference", 10)
            drv.wait_connected()
            assert drv.spin_until(lambda: ref_pub.get_subscription_count() > 0, 30)
            ref_pub.publish(Float64MultiArray(data=[0.5, 0.0, 0.0]))
            drv.spin_until(lambda: False, 0.3)
            drv.stream(100)
            assert drv.spin_until(lambda: len(drv.msgs["cmd"]) >= 100, 5)
        finally:
            drv.close()
    from flexlink_control.sim.loader import Setup

    ctrl = Setup.from_files(CONFIG / "fo_smc.yaml").controller
    expected = [ctrl.step(0.4, 0.4, 0.5).u_applied for _ in range(100)]
    np.testing.assert_allclose(
        [m.data[0] for m in drv.msgs["cmd"][:100]], expected, rtol=0, atol=1e-12
    )


@pytest.mark.flaky(reruns=2)
@pytest.mark.parametrize("pause", [0.2, 0.0])
def test_stall_answers_only_the_newest(tmp_path, pause):
    """fo_smc stopped (SIGSTOP) while 30 measurements arrive: when it runs again it steps its
    observer through all of them and answers only the newest, no burst of stale commands. Also
    with the stall right after the first lock, within its grace (``pause`` 0: all 31 were
    answered before the grace learnt the latency; once in CI with the 0.2 s pause, its stall
    falling at the grace's end)."""
    realtime_capable()
    dom = new_domain_id()
    over = {
        "safety.watchdog_periods": 500,
        "measurement.answer_newest_only": "true",
        "safety.hold_window": 0.25,  # its baseline tells the backlog (80 samples: no verdict)
    }
    with processes(("ctrl", _ctrl(**over)), domain_id=dom, tmp=tmp_path) as procs:
        drv = Driver(dom)
        try:
            drv.wait_connected()
            drv.stream(50)
            assert drv.spin_until(lambda: len(drv.msgs["cmd"]) >= 50, 5)
            drv.spin_until(lambda: False, pause)
            before = len(drv.msgs["cmd"])
            pid = procs["ctrl"].p.pid
            os.kill(pid, signal.SIGSTOP)
            try:
                drv.stream(30)
            finally:
                os.kill(pid, signal.SIGCONT)
            drv.spin_until(lambda: False, 0.5)
            after = len(drv.msgs["cmd"]) - before
            # the newest (a message sent just before SIGSTOP took); once in CI 98 came (the
            # watchdog's period), not seen again in 20 runs: its log says why when it fails
            assert 1 <= after <= 3, (after, drv.last_diag(), procs["ctrl"].output()[-4000:])
            assert drv.spin_until(
                lambda: (
                    drv.last_diag() is not None
                    and int(drv.diag_values().get("withheld_stale_answers", 0)) >= 27
                ),
                5,
            ), drv.diag_values()
            v = drv.diag_values()
            assert v["steps"] == "80"  # every measurement stepped the observer
        finally:
            drv.close()


# On the wall clock: on a machine 2.4x slower than the usual (2026-12-25's), the brake took 2.2 s
# to rest and plant_sim's 4 s had ended before the driver could acknowledge the safe torque once
# in a fresh-clone CI: the scenario is re-run, not loosened.
@pytest.mark.flaky(reruns=2)
@pytest.mark.parametrize("priority", [50, 0])
def test_ctrl_c_mid_move_brakes_to_rest(tmp_path, priority):
    """SIGINT of fo_smc 0.35 s into the paper's move (the arm at speed), with and without the
    real-time privilege (``rt.priority: 0``, as most users run): the arm comes to rest within
    0.5 rad of where it was, the last command plant_sim holds (a driver holds the last command
    it got) is the safe one, and fo_smc prints no traceback (issue 37's target)."""
    dom = new_domain_id()
    traj = tmp_path / "traj.npz"
    stats = tmp_path / "stats.json"
    ctrl_over = {"rt.priority": priority}
    plant_over = {
        "duration": 4.0,
        "trajectory_file": traj,
        "stats_file": stats,
        "wait_for_controller": 30.0,
        "rt.priority": priority,
    }
    with processes(
        ("ctrl", node_cmd(CTRL, CONFIG / "fo_smc.yaml", overrides=ctrl_over)),
        domain_id=dom,
        tmp=tmp_path,
    ) as procs:
        time.sleep(2.0)
        plant = Proc(
            node_cmd(PLANT, CONFIG / "plant_sim.yaml", overrides=plant_over),
            ros_env(dom),
            tmp_path / "plant.log",
        )
        try:
            t_end = time.monotonic() + 60
            while "running realtime" not in plant.output() and time.monotonic() < t_end:
                time.sleep(0.01)
            time.sleep(0.35)
            procs["ctrl"].p.send_signal(signal.SIGINT)
            assert procs["ctrl"].wait(15) == 0, procs["ctrl"].output()
            assert plant.wait(60) == 0, plant.output()
        finally:
            plant.stop()
        out = procs["ctrl"].output()
    assert "Traceback" not in out and "Exception" not in out, out
    assert "SIGINT: braking the arm to rest" in out, out
    assert "acknowledged by the driver" in out, out
    tj = np.load(traj)
    th, torque = tj["theta"], tj["torque"]
    assert np.max(np.abs(torque[:300])) > 0.4  # the move was under way (u_max 0.5 N m)
    vel = np.diff(th[-200:]) / 1e-3
    assert np.all(np.abs(vel) < 0.05), vel[-10:]  # at rest at the end
    assert np.all(torque[-500:] == 0.0), torque[-500:]  # the safe torque, held
    # the signal came about 0.35 s in (the plant's start line, then the sleep): the arm ends
    # within 0.5 rad of where it was then, whichever sample of 0.3..0.6 s that was
    assert all(abs(th[-1] - th[k]) < 0.5 for k in range(300, 600)), (th[300], th[-1])


def _send_now(drv, pos):
    """A measurement stamped with the wall clock (the hold check compares the two)."""
    m = JointState()
    m.header.stamp.sec, m.header.stamp.nanosec = divmod(time.time_ns(), 1_000_000_000)
    m.name = list(drv.names)
    m.position = [float(x) for x in pos]
    drv.pub.publish(m)


def test_a_backlog_before_the_first_lock_is_not_read_as_a_loop_not_held(tmp_path):
    """fo_smc stopped (SIGSTOP) before its first measurement while 300 arrive, then 150 more in
    real time: the backlog is stepped and withheld at the first lock, as after a gap, but not
    counted against the loop's hold (it stopped the excite node of a page's run 8 ms after its
    lock, "249 of the last 250 answers late", and the run never ended)."""
    realtime_capable()
    dom = new_domain_id()
    over = {
        "safety.watchdog_periods": 500,
        "measurement.answer_newest_only": "true",
        "safety.hold_window": 0.1,  # 100 samples: the backlog alone fills the window
    }
    with processes(("ctrl", _ctrl(**over)), domain_id=dom, tmp=tmp_path) as procs:
        drv = Driver(dom)
        try:
            drv.wait_connected()
            pid = procs["ctrl"].p.pid
            os.kill(pid, signal.SIGSTOP)
            try:
                for _ in range(300):
                    _send_now(drv, (0.4, 0.4))
                    time.sleep(1e-3)
            finally:
                os.kill(pid, signal.SIGCONT)
            t_next = time.perf_counter()
            for _ in range(150):
                _send_now(drv, (0.4, 0.4))
                t_next += 1e-3
                while time.perf_counter() < t_next:
                    drv.ex.spin_once(timeout_sec=max(0.0, t_next - time.perf_counter()))
            ok = drv.spin_until(
                lambda: (
                    drv.last_diag() is not None and int(drv.diag_values().get("steps", 0)) >= 450
                ),
                5,
            )
            assert ok, procs["ctrl"].output()[-3000:]
            assert int(drv.diag_values()["withheld_stale_answers"]) >= 1
            said = [m.status[0].message for m in drv.msgs["diag"]]
            assert not any("not held" in m or "controlled stop" in m for m in said), said
        finally:
            drv.close()
        out = procs["ctrl"].output()
    assert "the loop is not held" not in out, out


def test_excite_stopped_by_its_guards_brakes_ends_and_says_why(tmp_path):
    """The excite node whose run its guards stop (here the tip beyond safety.tip_limits) cannot
    finish its excitation: it brakes, commands the safe torque and exits 1 naming the reason,
    instead of holding the arm until someone stops it (a page's run waited 32 minutes)."""
    dom = new_domain_id()
    over = {
        **{k: v for k, v in SCRIPTED.items() if k != "monitor.enabled"},
        "safety.tip_limits": "[-0.5, 0.5]",
    }
    cmd = node_cmd("flexlink_control.nodes.excite", CONFIG / "excite.yaml", overrides=over)
    with processes(("excite", cmd), domain_id=dom, tmp=tmp_path) as procs:
        drv = Driver(dom)
        try:
            drv.wait_connected()
            drv.stream(100, pos=(0.3, 0.3))
            drv.stream(400, pos=(0.6, 0.6))  # beyond the limit, at rest
            code = procs["excite"].wait(20)
        finally:
            drv.close()
        out = procs["excite"].output()
    assert code == 1, out
    assert "excitation aborted after" in out and "beyond safety.tip_limits [-0.5, 0.5]" in out, out
    assert drv.msgs["cmd"][-1].data[0] == 0.0  # the safe torque last
    assert "Traceback" not in out, out


def test_a_burst_after_a_gap_is_not_read_as_a_loop_not_held(tmp_path):
    """The driver stops for 100 ms (the watchdog trips), then sends 300 measurements at once and
    goes on in real time: the burst reaches the loop over several takes, withheld and late, and
    is not judged for one hold window (it stopped the loop 55 ms after such a gap once, "250 of
    the last 250 answers late or withheld", and the arm was never driven again)."""
    realtime_capable()
    dom = new_domain_id()
    over = {
        "safety.watchdog_periods": 20,
        "measurement.answer_newest_only": "true",
        "safety.hold_window": 0.1,
    }
    with processes(("ctrl", _ctrl(**over)), domain_id=dom, tmp=tmp_path) as procs:
        drv = Driver(dom)

        def live(n):
            t_next = time.perf_counter()
            for _ in range(n):
                _send_now(drv, (0.4, 0.4))
                t_next += 1e-3
                while time.perf_counter() < t_next:
                    drv.ex.spin_once(timeout_sec=max(0.0, t_next - time.perf_counter()))

        try:
            drv.wait_connected()
            live(300)
            drv.spin_until(lambda: False, 0.1)  # the gap: the watchdog trips
            for _ in range(300):
                _send_now(drv, (0.4, 0.4))  # the burst
            live(300)
            assert drv.spin_until(
                lambda: (
                    drv.last_diag() is not None and int(drv.diag_values().get("steps", 0)) >= 900
                ),
                5,
            ), procs["ctrl"].output()[-3000:]
            assert int(drv.diag_values()["watchdog_trips"]) >= 1
        finally:
            drv.close()
        out = procs["ctrl"].output()
    assert "the loop is not held" not in out, out


# Through a Python relay on the wall clock: a stall of the relay on a busy 2-core machine
# (100-330 ms, seen in full-suite runs) is a gap the run then shows (a watchdog line, a late
# share): the scenario is re-run, not loosened; a run whose loop the hold stopped before the fault
# is run again too (relayed_run_held).
@pytest.mark.flaky(reruns=2)
def test_a_driver_frozen_mid_move_is_braked_to_rest_said_at_once_and_diagnostics_run(tmp_path):
    """Issue 42: a driver node between plant_sim and fo_smc that, 0.6 s into the paper's move,
    repeats its last sample with fresh stamps (a frozen encoder behind a driver that keeps
    publishing). fo_smc sees the freeze, brakes the link on the model and says so at once (one
    ERROR line, time-stamped within 0.1 s of the freeze); the arm ends within 0.2 rad of where the
    tip was and at rest (before: still moving, once 23 rad away, and said 7 s late). While the
    loop runs, /diagnostics comes once per diagnostics_period (1 s), not only on changes."""
    tj, out, rs, diags = relayed_run_held(tmp_path, ["--freeze", "0.6"], duration=6.0)
    tip = tj["tip_true"]
    # the freeze's sample in the plant's trajectory: the relay's first sample is the plant's
    # first (it waits for the relay's subscription), so 0.6 s is sample 600
    k_f = 600
    assert "the measurements are frozen" in out, out
    line = next(x for x in out.splitlines() if "the measurements are frozen" in x)
    assert line.startswith("[ERROR]"), line
    stamp = float(line.split("[")[2].split("]")[0])
    assert 0.0 <= stamp - rs["freeze_wall_ns"] * 1e-9 < 0.1, (stamp, rs)
    assert abs(tip[-1] - tip[k_f]) < 0.2, (tip[k_f], tip[-1])
    last = tip[-1000:]
    assert last.max() - last.min() < 3e-3, last.max() - last.min()
    assert "Traceback" not in out
    # the periodic messages: every diagnostics_period while running (the stop's own in between)
    t = np.array([d[0] for d in diags])
    assert len(t) >= 5, diags
    gaps = np.diff(t)
    assert np.max(gaps) < 1.1, gaps


# Through a Python relay on the wall clock: a stall of the relay on a busy 2-core machine
# (100-330 ms, seen in full-suite runs) is a gap the run then shows (a watchdog line, a late
# share): the scenario is re-run, not loosened; a run whose loop the hold stopped before the fault
# is run again too (relayed_run_held).
@pytest.mark.flaky(reruns=2)
def test_a_driver_frozen_from_its_first_sample_is_stopped_within_half_a_second(tmp_path):
    """A driver node that forwards plant_sim's first sample and then repeats it, its effort
    too, with fresh stamps (frozen from the start, while plant_sim takes the commands): it never
    shows that it applies them, so the frozen-source watch cannot judge; fo_smc stops it when
    the readings and the effort have repeated exactly for 0.5 s of commanding, and brakes the
    arm on the model. Before, the law pushed at u_max for confirm_timeout (2 s): offline the
    paper's arm ran more than 5 rad (test_monitor). Here it ends within 1 rad of its start,
    not quite at rest: the brake's model ran open loop for the 0.5 s (on the wall clock, the
    commands a period late) and left a drift of 5.4 mrad/s in the first run."""
    tj, out, rs, _ = relayed_run_held(tmp_path, ["--freeze", "0.0"], duration=4.0)
    tip = tj["tip_true"]
    assert "repeated exactly" in out, out
    line = next(x for x in out.splitlines() if "repeated exactly" in x)
    assert line.startswith("[ERROR]"), line
    stamp = float(line.split("[")[2].split("]")[0])
    assert 0.45 < stamp - rs["freeze_wall_ns"] * 1e-9 < 0.8, (stamp, rs)
    assert abs(tip[-1] - tip[0]) < 1.0, (tip[0], tip[-1])
    last = tip[-1000:]
    assert last.max() - last.min() < 0.02, last.max() - last.min()  # rad over the last second
    assert "Traceback" not in out


# Through a Python relay on the wall clock: a stall of the relay on a busy 2-core machine
# (100-330 ms, seen in full-suite runs) is a gap the run then shows (a watchdog line, a late
# share): the scenario is re-run, not loosened; a run whose loop the hold stopped before the fault
# is run again too (relayed_run_held).
@pytest.mark.flaky(reruns=2)
def test_a_driver_stalled_while_braking_on_the_model_leaves_the_arm_at_rest(tmp_path):
    """Issue 42: the driver freezes 0.6 s into the paper's move, and 0.1 s into the brake on
    the model its process stalls for 130 ms (fo_smc's watchdog trips and commands the safe
    torque; plant_sim's samples wait in the driver's queue and arrive as a backlog). fo_smc
    answers only the newest of the backlog and runs the brake's model through the rest with the
    torque the driver held: the arm ends at rest. Before, each sample of the backlog stepped the
    model with a brake command the driver never applied, sent in a burst (seen unprovoked
    through a loaded relay: the arm drifted 80.6 mrad/s, 0.44 rad away)."""
    tj, out, rs, _ = relayed_run_held(
        tmp_path, ["--freeze", "0.6", "--stall", "0.7", "0.13", "--relay-commands"], duration=5.0
    )
    tip = tj["tip_true"]
    assert rs["stall_wall_ns"] is not None, rs
    assert "the measurements are frozen" in out, out
    assert "watchdog: no valid measurement" in out, out  # the stall was seen as a gap
    assert "at rest, commanding" in out, out  # not given up (the brake hunted, before)
    assert abs(tip[-1] - tip[600]) < 0.2, (tip[600], tip[-1])
    last = tip[-1000:]
    # at rest but for one period of u_max: the watchdog's step from the brake's -u_max to the
    # safe torque reaches the driver near its tick through this relay (the answers in time are
    # ~1 ms old), and acts from that tick or the next; the model cannot tell which, and one
    # period off is u_max dt / J = 2.96 mrad/s on the paper's arm (J = J0 + rho L^3 / 3,
    # config/plant_sim.yaml). Within 1 mrad in 4-8 of 10 runs (bench_relay_stops.py,
    # docs/safety.md)
    assert last.max() - last.min() < 1e-3 + 0.5e-3 / 0.16867, last.max() - last.min()
    assert "Traceback" not in out


# Through a Python relay on the wall clock: a stall of the relay on a busy 2-core machine
# (100-330 ms, seen in full-suite runs) is a gap the run then shows (a watchdog line, a late
# share): the scenario is re-run, not loosened.
@pytest.mark.flaky(reruns=2)
def test_a_healthy_relaying_driver_is_not_stopped(tmp_path):
    """A Python driver node forwarding every sample (with a little latency and jitter): no
    monitor stop (issue 42: the monitor once stopped such a driver at 0.42 s), and the paper's
    move settles through it; or, where this machine cannot answer through the relay in time
    (the loop's hold: more than half of 250 answers late), the hold's stop brakes the arm to
    rest, as the issue's target allows. Here on 2026-12-25 the hold stopped every run whose log
    was read (6 of 6, 126-141 of 250 late; the code before this change too); the same
    relay without the added latency held 5 of 5 (bench_relay_stops.py). Since the hold allows
    what the design is verified for (two periods here), it stopped 2 of 6 such runs, the one
    period before 5 of 6, the runs alternated (docs/safety.md). Rest is the brake's
    (its ``rest_speed``, 10 mrad/s, the issue's Ctrl-C target): the issue's 1 mrad over the
    last second was missed in 2 of 3 such runs (1.95 and 3.2 mrad, docs/safety.md)."""
    tj, out, rs, diags = relayed_run(tmp_path, ["--latency", "0.0002", "--jitter", "0.0002"])
    stops = [ln for ln in out.splitlines() if "controlled stop" in ln or "safe stop" in ln]
    tip = tj["tip_true"]
    if any("the loop is not held" in ln for ln in stops[:1]):
        assert np.ptp(tip[-1000:]) < 0.01, np.ptp(tip[-1000:])  # braked to the brake's rest
        assert "at rest, commanding" in out, out
        return
    assert not stops, out
    assert abs(tip[-1] - math.pi / 4) < 1e-3, tip[-1]


# Through a Python relay on the wall clock: a stall of the relay on a busy 2-core machine
# (100-330 ms, seen in full-suite runs) is a gap the run then shows (a watchdog line, a late
# share): the scenario is re-run, not loosened; a run whose loop the hold stopped before the fault
# is run again too (relayed_run_held).
@pytest.mark.flaky(reruns=2)
def test_a_relaying_driver_that_drops_samples_is_not_stopped(tmp_path):
    """A driver node that loses 2 % of the samples on their way (each dropped at random, the
    stamps of the rest as they were): fo_smc answers every sample it gets, the watchdog does not
    trip on the 2 ms gaps, no guard stops the loop, and the paper's move settles through it."""
    tj, out, rs, diags = relayed_run_held(tmp_path, ["--drop", "0.02"])
    assert rs["dropped"] > 20, rs  # about 100 of the 5000
    assert "controlled stop" not in out and "safe stop" not in out, out
    said = [ln for ln in out.splitlines() if ln.startswith(("[WARN]", "[ERROR]"))]
    # no watchdog line (its one trip is the run's end) and no other: the loop's hold may say it
    # is barely held, which is this machine's timing through a Python relay, not the drops (the
    # healthy relay's runs said it too, 30-46 of 250 late, in 4 of 4 runs here)
    said = [ln for ln in said if "the loop is barely held" not in ln]
    assert not said, said
    assert "1 watchdog trips" in out, out
    tip = tj["tip_true"]
    assert abs(tip[-1] - math.pi / 4) < 1e-3, tip[-1]
