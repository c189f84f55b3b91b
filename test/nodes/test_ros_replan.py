"""The re-planned move in fo_smc (reference.replan): the fit in the planner process, the rest of
the move switched in at its handover, as offline."""

from __future__ import annotations

import re
import time

import numpy as np
import pytest

rclpy = pytest.importorskip("rclpy")

from flexlink_control.cli import main as cli_main  # noqa: E402
from flexlink_control.sim.loader import Setup  # noqa: E402
from flexlink_control.sim.simulate import settling_time  # noqa: E402

from rosutil import CONFIG, Proc, new_domain_id, node_cmd, processes, ros_env  # noqa: E402

PLANT = "flexlink_sim.node"
CTRL = "flexlink_control.nodes.fo_smc"
CTRL_FILE = CONFIG / "physical/fo_smc_planned.yaml"
PLANT_FILE = CONFIG / "physical/plant_sim.yaml"
#: the physical link with a 0.03 kg payload the design does not know
PAYLOAD = {"model.m_p": 0.03}


@pytest.fixture(scope="module")
def plan_file(tmp_path_factory):
    out = tmp_path_factory.mktemp("plan") / "plan.json"
    assert cli_main(["plan", str(CTRL_FILE), "--out", str(out), "--quiet"]) == 0
    return out


def test_a_re_planned_move_in_lockstep_is_the_offline_one(tmp_path, plan_file):
    """Lockstep (the loop waits for the fit, a slice a sample, as the plant waits for it): the
    torques and the ground truth equal the offline loop of the same parameters (Setup.run) to
    1e-9, the payload found, the rest switched in at identify + handover, said in one INFO line;
    and the move settles far sooner than the plan as made (2.658 s, issue 44)."""
    dom = new_domain_id()
    duration = 2.0
    over = {
        "reference.plan_file": str(plan_file),
        "reference.replan": "true",
        "reference.replan_handover": 0.3,
    }
    traj = tmp_path / "traj.npz"
    with processes(
        ("ctrl", node_cmd(CTRL, CTRL_FILE, overrides={"use_sim_time": "true"} | over)),
        (
            "plant",
            node_cmd(
                PLANT,
                PLANT_FILE,
                overrides={
                    "timing": "lockstep",
                    "duration": duration,
                    "trajectory_file": traj,
                }
                | PAYLOAD,
            ),
        ),
        domain_id=dom,
        tmp=tmp_path,
    ) as procs:
        assert procs["plant"].wait(120) == 0, procs["plant"].output() + procs["ctrl"].output()
        procs["ctrl"].stop()
        log = procs["ctrl"].output()
    ros = np.load(traj)
    s = Setup.from_files(
        CTRL_FILE,
        PLANT_FILE,
        scenario="planned",
        controller_overrides={k: (v == "true" if v == "true" else v) for k, v in over.items()},
        plant_overrides=PAYLOAD,
    )
    tr = s.run(duration)
    law = s.controller
    assert law.phase == "fitted" and law.switched_at == 500, (law.phase, law.fallback)
    assert abs(law.payload - 0.03) < 0.005, law.arm
    n = tr.t.size
    bad = np.flatnonzero(np.abs(ros["torque"][:n] - tr.u) > 1e-9)
    assert bad.size == 0, (bad[:5], ros["torque"][bad[:5]], tr.u[bad[:5]], log)
    np.testing.assert_allclose(ros["tip_true"][:n], tr.tip_true, rtol=0, atol=1e-9)
    said = re.findall(
        r"re-planned move: the arm at x [0-9.]+ with a 0\.0[23][0-9]* kg tip mass.*switched in at "
        r"0\.500 s",
        log,
    )
    assert len(said) == 1, log
    assert "rehearsal fit" in log, log
    ts = settling_time(tr.t, tr.tip_true - law.plan.target, 1e-3)
    assert ts < 1.5, ts


def test_a_re_planned_move_on_the_wall_clock_switches_or_says_why_and_settles(tmp_path, plan_file):
    """On the wall clock (plant_sim realtime, the payload arm): the fit runs in the planner
    process while the loop goes on; the rest is switched in at the first slot the fit makes, or
    the plan as made goes on and the line says why (a busy machine). Either way no stop, one
    line of the switch (and one of the guards for the arm fitted taking over), and the tip within
    1 mrad at the end. Which of the two, and how fast, is
    the machine's: docs/design.md gives the runs measured."""
    dom = new_domain_id()
    traj = tmp_path / "traj.npz"
    with processes(
        (
            "ctrl",
            node_cmd(
                CTRL,
                CTRL_FILE,
                overrides={"reference.plan_file": str(plan_file), "reference.replan": "true"},
            ),
        ),
        domain_id=dom,
        tmp=tmp_path,
    ) as procs:
        time.sleep(4.0)  # the planner's rehearsal
        procs["plant"] = Proc(
            node_cmd(
                PLANT,
                PLANT_FILE,
                overrides={"timing": "realtime", "duration": 4.0, "trajectory_file": traj}
                | PAYLOAD,
            ),
            ros_env(dom),
            tmp_path / "plant.log",
        )
        assert procs["plant"].wait(60) == 0, procs["plant"].output()
        procs["ctrl"].stop()
        log = procs["ctrl"].output()
    switched = re.findall(r"re-planned move: the arm at x .*switched in at ([0-9.]+) s", log)
    kept = re.findall(r"re-planned move: the plan as made goes on: (.*)", log)
    assert len(switched) + len(kept) == 1, log
    if switched:  # the slots: 0.3 s after the identification's 0.2 s, then every 0.1 s to 1.4 s
        assert 0.5 - 1e-9 <= float(switched[0]) <= 1.4 + 1e-9, log
        # the guards for the arm fitted (their job after the fit's) take over after the switch
        took = re.findall(r"monitor and the brake judge on the arm fitted from ([0-9.]+) s", log)
        assert len(took) == 1 and float(took[0]) >= float(switched[0]), log
    assert "controlled stop" not in log, log
    ros = np.load(traj)
    assert abs(ros["tip_true"][-1] - np.pi / 4) < 1e-3, (ros["tip_true"][-1], log)
