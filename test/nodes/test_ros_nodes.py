"""The real nodes, as separate processes, on their own ROS domain."""

from __future__ import annotations

import json
import math
import re
import signal

import numpy as np
import pytest

rclpy = pytest.importorskip("rclpy")

from sensor_msgs.msg import JointState  # noqa: E402
from std_msgs.msg import Float64MultiArray  # noqa: E402

from flexlink_control.cli import main as cli_main  # noqa: E402
from flexlink_control.core.params import load_params_file  # noqa: E402
from flexlink_control.sim.loader import Setup  # noqa: E402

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

PLANT = "flexlink_sim.node"
CTRL = "flexlink_control.nodes.fo_smc"


@pytest.mark.parametrize(
    "ctrl_file, plant_file, scenario",
    [
        ("fo_smc.yaml", "plant_sim.yaml", None),
        # the quasi-static feedforward (reference.feedforward) through the node: the reference's
        # third and fourth derivatives reach the law as offline
        ("physical/fo_smc.yaml", "physical/plant_sim.yaml", "tracking"),
        # a planned move (flexlink plan): the plan file's reference and feedforward, with the
        # design re-tuned for it (config/physical/fo_smc_planned.yaml)
        ("physical/fo_smc_planned.yaml", "physical/plant_sim.yaml", "planned"),
    ],
)
def test_lockstep_reproduces_offline(tmp_path, ctrl_file, plant_file, scenario):
    dom = new_domain_id()
    duration = 2.0
    over = {}
    if scenario == "planned":
        plan = tmp_path / "plan.json"
        assert cli_main(["plan", str(CONFIG / ctrl_file), "--out", str(plan), "--quiet"]) == 0
        over["reference.plan_file"] = str(plan)
    probe = Probe(
        dom,
        {
            "gt": (Float64MultiArray, "/plant_sim/ground_truth"),
            "sig": (Float64MultiArray, "/fo_smc/signals"),  # batches (core.telemetry)
            "js": (JointState, "/joint_states"),
        },
    )
    stats = tmp_path / "stats.json"
    try:
        with processes(
            (
                "ctrl",
                node_cmd(
                    CTRL,
                    CONFIG / ctrl_file,
                    overrides={"use_sim_time": "true"}
                    | ({"reference.mode": scenario} if scenario else {})
                    | over,
                ),
            ),
            domain_id=dom,
            tmp=tmp_path,
        ) as procs:
            # The probe must be connected to the controller's signals before the run starts.
            assert probe.spin_until(
                lambda: probe.node.count_publishers("/fo_smc/signals") > 0, 60
            ), procs["ctrl"].output()
            probe.spin_until(lambda: False, 0.5)
            procs["plant"] = Proc(
                node_cmd(
                    PLANT,
                    CONFIG / plant_file,
                    overrides={
                        "timing": "lockstep",
                        "duration": duration,
                        "stats_file": stats,
                        "min_subscribers": 2,
                    },
                ),
                ros_env(dom),
                tmp_path / "plant.log",
            )
            n = int(duration * 1000) + 1

            ok = probe.spin_until(
                lambda: len(probe.msgs["sig"]) >= n and len(probe.msgs["gt"]) >= n, 120
            )
            assert procs["plant"].wait(60) == 0, procs["plant"].output()
            assert ok, (
                len(probe.msgs["sig"]),
                len(probe.msgs["gt"]),
                procs["plant"].output(),
                procs["ctrl"].output(),
            )
    finally:
        probe.close()
    st = json.loads(stats.read_text())
    assert st["measurements"] == n and st["commands"] == n and st["late_commands"] == 0
    # The same computation offline.
    tr = Setup.from_files(
        CONFIG / ctrl_file, CONFIG / plant_file, scenario=scenario, controller_overrides=over
    ).run(duration)
    gt = probe.msgs["gt"][:n]
    sig = probe.msgs["sig"][:n]  # the probe unpacks the batches into rows
    ks = [round((m.header.stamp.sec * 1e9 + m.header.stamp.nanosec) / 1e6) for m in gt]
    assert ks == list(range(n))
    tip_ros = np.array([m.position[3] for m in gt])
    theta_ros = np.array([m.position[0] for m in gt])
    u_ros = np.array([m.position[4] for m in sig])
    sigma_ros = np.array([m.position[0] for m in sig])
    np.testing.assert_allclose(tip_ros, tr.tip_true, rtol=0, atol=1e-9)
    np.testing.assert_allclose(theta_ros, tr.theta, rtol=0, atol=1e-9)
    np.testing.assert_allclose(u_ros, tr.u, rtol=0, atol=1e-9)
    np.testing.assert_allclose(sigma_ros, tr.sigma, rtol=0, atol=1e-9)


def test_realtime_1khz_reaches_target(tmp_path):
    """The suite's one real-time run, tolerant: 4 s of the demo's loop at 1 kHz, every
    measurement answered (or its answer withheld behind a newer one), the tip at the target
    within 1 mrad. How many answers a busy machine makes the node withhold, how late and how
    fast are figures of the machine's scheduling: bench/bench_stress.py measures them."""
    realtime_capable()
    dom = new_domain_id()
    stats = tmp_path / "stats.json"
    with processes(
        (
            "plant",
            node_cmd(
                PLANT,
                CONFIG / "plant_sim.yaml",
                overrides={"timing": "realtime", "duration": 4.0, "stats_file": stats},
            ),
        ),
        ("ctrl", node_cmd(CTRL, CONFIG / "fo_smc.yaml")),
        domain_id=dom,
        tmp=tmp_path,
    ) as procs:
        assert procs["plant"].wait(60) == 0, procs["plant"].output()
        procs["ctrl"].stop()
        log = procs["ctrl"].output()
    st = json.loads(stats.read_text())
    assert abs(st["period_median_us"] - 1000.0) < 20.0, (
        st
    )  # speed itself is measured in bench/, not here
    # every measurement answered, or its answer withheld because newer ones waited behind it
    withheld = int(re.search(r"(\d+) stale answers withheld", log).group(1))
    assert st["commands"] + withheld >= 0.98 * st["measurements"], (st, withheld, log)
    x = np.array(st["final_state"])
    c = load_params_file(CONFIG / "plant_sim.yaml", "plant_sim")
    tip = x[0] + np.dot(c["model.phi_tip"], x[1:6]) / 1.0
    assert abs(tip - math.pi / 4) < 1e-3, (tip, st)


def test_lockstep_disturbance_rejection_in_the_node(tmp_path):
    """The node with config/fo_smc.yaml against a plant with a 0.05 N m offset
    torque and half a period of input delay: no steady tip error (< 0.05 mrad)."""
    dom = new_domain_id()
    stats = tmp_path / "stats.json"
    plant_over = {"timing": "lockstep", "duration": 4.0, "stats_file": stats}
    plant_over.update({"disturbance": 0.05, "delay": 0.5})
    with processes(
        (
            "ctrl",
            node_cmd(CTRL, CONFIG / "fo_smc.yaml", overrides={"use_sim_time": "true"}),
        ),
        ("plant", node_cmd(PLANT, CONFIG / "plant_sim.yaml", overrides=plant_over)),
        domain_id=dom,
        tmp=tmp_path,
    ) as procs:
        assert procs["plant"].wait(120) == 0, procs["plant"].output() + procs["ctrl"].output()
    x = np.array(json.loads(stats.read_text())["final_state"])
    c = load_params_file(CONFIG / "plant_sim.yaml", "plant_sim")
    tip = x[0] + np.dot(c["model.phi_tip"], x[1:6])
    assert abs(tip - math.pi / 4) < 5e-5, tip


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_nodes_exit_cleanly_on_signal(tmp_path, sig):
    dom = new_domain_id()
    with processes(
        ("plant", node_cmd(PLANT, CONFIG / "plant_sim.yaml")),
        ("ctrl", node_cmd(CTRL, CONFIG / "fo_smc.yaml")),
        domain_id=dom,
        tmp=tmp_path,
    ) as procs:
        probe = Probe(dom, {"js": (JointState, "/joint_states")})
        try:
            assert probe.spin_until(lambda: len(probe.msgs["js"]) > 200, 30), procs[
                "plant"
            ].output()
        finally:
            probe.close()
        for name in ("ctrl", "plant"):
            rc = procs[name].stop(sig, timeout=10)
            assert rc == 0, (name, rc, procs[name].output())


def test_fo_smc_refuses_invalid_design(tmp_path):
    dom = new_domain_id()
    with processes(
        ("ctrl", node_cmd(CTRL, CONFIG / "paper_as_printed.yaml")), domain_id=dom, tmp=tmp_path
    ) as procs:
        rc = procs["ctrl"].wait(60)
        out = procs["ctrl"].output()
    assert rc == 1
    fatal = [ln for ln in out.splitlines() if "FATAL" in ln]
    assert len(fatal) == 1 and "condition 2" in fatal[0], out
    assert "Traceback" not in out


def test_remapping_and_joint_names(tmp_path):
    # Other joint names, remapped topics: only parameters and remapping change.
    dom = new_domain_id()
    stats = tmp_path / "stats.json"
    with processes(
        (
            "plant",
            node_cmd(
                PLANT,
                CONFIG / "plant_sim.yaml",
                overrides={
                    "timing": "lockstep",
                    "duration": 0.5,
                    "stats_file": stats,
                    "joints.hub": "j_hub",
                    "joints.tip": "j_tip",
                },
                remaps={
                    "/joint_states": "/arm/joint_states",
                    "/effort_controller/commands": "/arm/effort/commands",
                },
            ),
        ),
        (
            "ctrl",
            node_cmd(
                CTRL,
                CONFIG / "fo_smc.yaml",
                overrides={
                    "use_sim_time": "true",
                    "joints.hub": "j_hub",
                    "joints.tip": "j_tip",
                    "joints.command": "[j_hub]",
                },
                remaps={
                    "/joint_states": "/arm/joint_states",
                    "/effort_controller/commands": "/arm/effort/commands",
                },
            ),
        ),
        domain_id=dom,
        tmp=tmp_path,
    ) as procs:
        assert procs["plant"].wait(60) == 0, procs["plant"].output() + procs["ctrl"].output()
    st = json.loads(stats.read_text())
    assert st["commands"] == st["measurements"] == 501


def test_lockstep_with_timing_faults_reproduces_the_offline_node_loop(tmp_path):
    """Late and lost commands through plant_sim's command channel (lockstep, one period of
    delay, faults.*), fo_smc with the one-period contract correcting its observer from the
    reported effort: the ground truth equals the offline loop of the same parameters
    (Setup.run: run_closed_loop_timed) to 1e-9."""
    dom = new_domain_id()
    duration = 1.5
    faults = {
        "delay": 1.0,
        "faults.late_probability": 0.2,
        "faults.late_periods": 2,
        "faults.lost_probability": 0.1,
        "faults.seed": 3,
    }
    traj = tmp_path / "traj.npz"
    with processes(
        (
            "ctrl",
            node_cmd(
                CTRL,
                CONFIG / "fo_smc.yaml",
                overrides={"use_sim_time": "true", "control.delay_periods": 1},
            ),
        ),
        (
            "plant",
            node_cmd(
                PLANT,
                CONFIG / "plant_sim.yaml",
                overrides={
                    "timing": "lockstep",
                    "duration": duration,
                    "trajectory_file": traj,
                    **faults,
                },
            ),
        ),
        domain_id=dom,
        tmp=tmp_path,
    ) as procs:
        assert procs["plant"].wait(120) == 0, procs["plant"].output() + procs["ctrl"].output()
    ros = np.load(traj)
    s = Setup.from_files(CONFIG / "fo_smc.yaml", CONFIG / "plant_sim.yaml", plant_overrides=faults)
    tr = s.run(duration)
    assert tr.timing["late_commands"] > 100 and tr.timing["lost_commands"] > 50
    n = tr.t.size
    np.testing.assert_allclose(ros["tip_true"][:n], tr.tip_true, rtol=0, atol=1e-9)
    np.testing.assert_allclose(ros["torque"][:n], tr.u, rtol=0, atol=1e-9)


def test_realtime_plant_refuses_simulated_faults(tmp_path):
    dom = new_domain_id()
    over = {"timing": "realtime", "faults.lost_probability": 0.1}
    with processes(
        ("plant", node_cmd(PLANT, CONFIG / "plant_sim.yaml", overrides=over)),
        domain_id=dom,
        tmp=tmp_path,
    ) as procs:
        assert procs["plant"].wait(60) == 1
        out = procs["plant"].output()
    assert "faults.* are simulated in lockstep and offline" in out, out


def test_goals_are_planned_and_moved_to_in_turn(tmp_path):
    """reference.mode planned without a plan file: fo_smc holds the first measured angle, plans a
    minimum-time move per goal on ~/goal in its planner process, and starts each when its plan is
    ready and the move before it has ended; a goal outside the tip limits is refused. The
    lockstep run is the offline loop of the same moves (their plans and start times) to 1e-9."""
    import math

    from std_msgs.msg import Float64

    from flexlink_control.core.planning import MoveSequence, plan_move
    from flexlink_control.sim.simulate import run_closed_loop

    dom = new_domain_id()
    goals = (math.pi / 4, 0.5)
    # the probe on /joint_states too: the plant starts once it and fo_smc are matched (a probe
    # matched late missed the first 1.2 s of ground truth in CI)
    probe = Probe(
        dom,
        {
            "gt": (Float64MultiArray, "/plant_sim/ground_truth"),
            "js": (JointState, "/joint_states"),
        },
    )
    goal_pub = probe.node.create_publisher(Float64, "/fo_smc/goal", 10)
    stats = tmp_path / "stats.json"
    over = {"use_sim_time": "true", "reference.mode": "planned"}
    try:
        with processes(
            ("ctrl", node_cmd(CTRL, CONFIG / "fo_smc.yaml", overrides=over)),
            domain_id=dom,
            tmp=tmp_path,
        ) as procs:
            assert probe.spin_until(
                lambda: probe.node.count_subscribers("/fo_smc/goal") > 0, 60
            ), procs["ctrl"].output()
            # stopped below, once both moves are done
            procs["plant"] = _lockstep_plant(dom, tmp_path, 60.0, stats, min_subscribers=2)
            assert probe.spin_until(lambda: len(probe.msgs["gt"]) > 100, 60)
            for g in (10.0, *goals):  # the first is outside safety.tip_limits
                goal_pub.publish(Float64(data=g))
                probe.spin_until(lambda: False, 0.05)
            # the planner runs niced beside the loop: its time is the machine's, not the test's
            assert probe.spin_until(
                lambda: len(re.findall("started at", procs["ctrl"].output())) == 2, 60
            ), procs["ctrl"].output()
            t2 = float(re.findall(r"started at t = ([0-9.]+) s", procs["ctrl"].output())[1])
            n = int(round((t2 + 1.5) * 1000))  # the second move (0.85 s) and its settling
            assert probe.spin_until(lambda: len(probe.msgs["gt"]) >= n, 60)
            assert procs["plant"].stop() == 0, procs["plant"].output()
            procs["ctrl"].stop()
            log = procs["ctrl"].output()
    finally:
        probe.close()
    assert "goal 10.0 rad refused: outside safety.tip_limits" in log, log
    starts = [float(x) for x in re.findall(r"started at t = ([0-9.]+) s", log)]
    assert len(starts) == 2, log
    # offline: the same moves at the same times (a planned controller is built from any plan)
    _write_plan(tmp_path / "p.json")
    s = Setup.from_files(
        CONFIG / "fo_smc.yaml",
        CONFIG / "plant_sim.yaml",
        scenario="planned",
        controller_overrides={"reference.plan_file": str(tmp_path / "p.json")},
    )
    hold = float(s.plant.ss.C[1] @ s.plant.x)
    seq = MoveSequence(s.design, hold)
    cfg = s.config
    md = cfg.model.modal(5)
    start = hold
    for t0, g in zip(starts, goals, strict=True):
        seq.add(t0, plan_move(md, cfg.dt, start, g, cfg.control.u_max, margin=0.2))
        start = g
    assert starts[1] >= starts[0] + seq.moves[0][1].plan.horizon - 1e-9  # one after the other
    tr = run_closed_loop(s.controller, s.plant, seq, (n - 1) * 1e-3)
    gt = {_sample(m): m for m in probe.msgs["gt"]}  # the probe may miss the first samples
    ks = [k for k in range(n) if k in gt]
    assert len(ks) > 0.9 * n
    tip_ros = np.array([gt[k].position[3] for k in ks])
    np.testing.assert_allclose(tip_ros, tr.tip_true[ks], rtol=0, atol=1e-9)
    assert abs(tip_ros[-1] - goals[1]) < 1e-3


def _write_plan(path) -> None:
    """Any plan file of the shipped arm (Setup needs one to build a planned controller)."""
    assert cli_main(["plan", "--out", str(path), "--quiet", "--no-figures"]) == 0


def test_a_deflection_sensor_through_the_nodes(tmp_path):
    """plant_sim with tip_signal deflection publishes alpha = theta_t - theta_c in the tip joint;
    fo_smc with joints.tip_signal deflection reads theta_t = theta_c + alpha: in lockstep the
    loop is the offline one to 1e-9 (and the absolute-angle loop, without noise)."""
    duration = 1.0
    n = int(duration * 1000) + 1
    msgs = _lockstep_run(
        tmp_path,
        {
            "gt": (Float64MultiArray, "/plant_sim/ground_truth"),
            "js": (JointState, "/joint_states"),
        },
        duration,
        CONFIG / "fo_smc.yaml",
        {"use_sim_time": "true", "joints.tip_signal": "deflection"},
        tip_signal="deflection",
    )

    gt = {_sample(m): m for m in msgs["gt"]}
    js = {_sample(m): m for m in msgs["js"]}
    both = [i for i in range(n) if i in gt and i in js]  # a probe may miss the first samples
    assert len(both) > 0.9 * n
    tip_true = np.array([gt[i].position[3] for i in both])
    alpha = np.array([js[i].position[1] for i in both])
    hub = np.array([js[i].position[0] for i in both])
    np.testing.assert_allclose(alpha, tip_true - hub, rtol=0, atol=1e-12)  # no noise: alpha
    tr = Setup.from_files(
        CONFIG / "fo_smc.yaml",
        CONFIG / "plant_sim.yaml",
        plant_overrides={"tip_signal": "deflection"},
    ).run(duration)
    np.testing.assert_allclose(tip_true, tr.tip_true[both], rtol=0, atol=1e-9)
    assert abs(alpha).max() > 1e-3  # the link does bend: the channel is not the tip angle


def test_the_rotary_flexible_link_rig_through_the_nodes(tmp_path):
    """The rig preset on its own topics (config/rotary_flexible_link/): plant_sim as the
    stand-in driver publishes the servo's encoder and the strain gauge's deflection under the
    rig's joint names, fo_smc commands volts on the voltage interface's controller
    (command_topic /voltage_controller/commands, up to its 10 V), and in lockstep the loop is
    the offline one to 1e-9 (encoder steps, gauge noise and all)."""
    from std_msgs.msg import Float64MultiArray

    rig = CONFIG / "rotary_flexible_link"
    duration = 0.6
    n = int(duration * 1000) + 1
    msgs = _lockstep_run(
        tmp_path,
        {
            "gt": (Float64MultiArray, "/plant_sim/ground_truth"),
            "js": (JointState, "/joint_states"),
            "cmd": (Float64MultiArray, "/voltage_controller/commands"),
        },
        duration,
        rig / "fo_smc.yaml",
        {"use_sim_time": "true"},
        file=rig / "plant_sim.yaml",
    )

    assert list(msgs["js"][-1].name) == ["servo", "deflection"]
    gt = {_sample(m): m for m in msgs["gt"]}
    ks = [k for k in range(n) if k in gt]
    assert len(ks) > 0.9 * n
    tr = Setup.from_files(rig / "fo_smc.yaml", rig / "plant_sim.yaml").run(duration)
    tip_true = np.array([gt[k].position[3] for k in ks])
    np.testing.assert_allclose(tip_true, tr.tip_true[ks], rtol=0, atol=1e-9)
    cmds = np.array([m.data[0] for m in msgs["cmd"]])
    assert np.abs(cmds).max() == pytest.approx(10.0)  # volts: a torque of 10 N m it is not
    assert abs(tr.tip_true[-1] - math.pi / 4) < 1e-3  # 45 degrees in 0.6 s


def _lockstep_run(tmp_path, topics, duration, ctrl_file, ctrl_over, **plant_over) -> dict:
    """fo_smc from ``ctrl_file`` with ``ctrl_over``, then plant_sim in lockstep for
    ``duration`` s (``plant_over``: a ``file`` and overrides) once fo_smc listens; returns the
    messages a probe took on ``topics`` ({key: (type, topic)})."""
    dom = new_domain_id()
    probe = Probe(dom, topics)
    n = int(duration * 1000) + 1
    try:
        with processes(
            ("ctrl", node_cmd(CTRL, ctrl_file, overrides=ctrl_over)), domain_id=dom, tmp=tmp_path
        ) as procs:
            assert probe.spin_until(
                lambda: probe.node.count_subscribers("/joint_states") > 1, 60
            ), procs["ctrl"].output()
            stats = tmp_path / "stats.json"
            procs["plant"] = _lockstep_plant(
                dom, tmp_path, duration, stats, min_subscribers=2, **plant_over
            )
            assert procs["plant"].wait(120) == 0, procs["plant"].output()
            probe.spin_until(lambda: all(len(probe.msgs[k]) >= n for k in ("gt", "js")), 10)
    finally:
        probe.close()
    return probe.msgs


def _lockstep_plant(dom, tmp_path, duration, stats, file=None, **over) -> Proc:
    """plant_sim in lockstep with the shipped file (or ``file``) and ``over``, logging to
    tmp_path/plant.log."""
    return Proc(
        node_cmd(
            PLANT,
            file or CONFIG / "plant_sim.yaml",
            overrides={"timing": "lockstep", "duration": duration, "stats_file": stats, **over},
        ),
        ros_env(dom),
        tmp_path / "plant.log",
    )


def _sample(m) -> int:
    """The sample index of a message stamped at k ms (lockstep from t = 0)."""
    return round((m.header.stamp.sec * 1e9 + m.header.stamp.nanosec) / 1e6)


def test_a_dither_through_the_nodes_on_an_arm_with_friction(tmp_path):
    """Issue 35's dither and friction compensation as fo_smc runs them (control.dither_amplitude
    and control.friction_compensation from the parameters) against plant_sim with hub friction,
    in lockstep: the offline
    loop to 1e-9, and the command carries the dither (it differs from the loop without it by
    about the dither's amplitude)."""
    from std_msgs.msg import Float64MultiArray

    phys = CONFIG / "physical"
    friction = {"friction.coulomb": 0.02, "friction.stiction": 0.03}
    # with the compensation of the identified friction (its ring of hub angles in the node too)
    dither = {"control.dither_amplitude": 0.05, "control.friction_compensation": 0.02}
    duration = 1.0
    n = int(duration * 1000) + 1
    msgs = _lockstep_run(
        tmp_path,
        {
            "gt": (Float64MultiArray, "/plant_sim/ground_truth"),
            "js": (JointState, "/joint_states"),
        },
        duration,
        phys / "fo_smc.yaml",
        {"use_sim_time": "true", **dither},
        file=phys / "plant_sim.yaml",
        **friction,
    )
    gt = {_sample(m): m for m in msgs["gt"]}
    ks = [k for k in range(n) if k in gt]
    assert len(ks) > 0.9 * n
    s = Setup.from_files(
        phys / "fo_smc.yaml",
        phys / "plant_sim.yaml",
        plant_overrides=friction,
        controller_overrides=dither,
    )
    tr = s.run(duration)
    tip_true = np.array([gt[k].position[3] for k in ks])
    np.testing.assert_allclose(tip_true, tr.tip_true[ks], rtol=0, atol=1e-9)
    plain = Setup.from_files(
        phys / "fo_smc.yaml", phys / "plant_sim.yaml", plant_overrides=friction
    ).run(duration)
    assert np.max(np.abs(tr.u - plain.u)) > 0.03
    # ... and the tip of the two loops differs far beyond the agreement above
    assert np.max(np.abs(tr.tip_true[ks] - plain.tip_true[ks])) > 1e-7
