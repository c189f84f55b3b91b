"""flexlink goal: goals sent to a running fo_smc in turn, each move judged from the measured
tip."""

from __future__ import annotations

import json

import pytest

from cliutil import flexlink


@pytest.mark.parametrize(
    "args, message",
    [
        (["nan"], "a goal must be a finite angle"),
        (["0.5", "--tolerance", "0"], "--tolerance must be positive"),
        (["0.5", "--timeout", "0"], "--hold must be >= 0 and --timeout positive"),
    ],
)
def test_goal_bad_input(args, message):
    r = flexlink("goal", *args)
    assert r.returncode == 2, r.stderr
    assert message in r.stderr and len(r.stderr.strip().splitlines()) == 1, r.stderr


@pytest.mark.ros
def test_goals_to_a_running_fo_smc_settle_and_are_judged_from_the_measured_tip(tmp_path):
    """plant_sim on the wall clock and fo_smc in planned mode (goals on ~/goal), as a user runs
    them; ``flexlink goal 0.6 0.3`` sends the second once the first move has ended and prints
    each move's settling from the measured tip: both settle within 1 mrad, within 1 s of their
    plans' end (the planned move settles with its plan on the paper's arm: within 1 mrad of the
    goal a little before the plan's last sample)."""
    from rosutil import CONFIG, Proc, new_domain_id, node_cmd, ros_env

    dom = new_domain_id()
    env = ros_env(dom)
    # both commands first: the wall-clock plant's may skip the test (the machine's real time),
    # which must not leave fo_smc running
    ctrl_cmd = node_cmd(
        "flexlink_control.nodes.fo_smc",
        CONFIG / "fo_smc.yaml",
        overrides={"reference.mode": "planned"},
    )
    plant_cmd = node_cmd(
        "flexlink_sim.node",
        CONFIG / "plant_sim.yaml",
        overrides={"duration": 40.0, "wait_for_controller": 60.0},
    )
    ctrl = Proc(ctrl_cmd, env, tmp_path / "ctrl.log")
    plant = Proc(plant_cmd, env, tmp_path / "plant.log")
    out = tmp_path / "goals.json"
    try:
        import os
        import subprocess
        import sys

        from cliutil import ROOT

        r = subprocess.run(
            [sys.executable, "-m", "flexlink_control.cli", "goal", "0.6", "0.3"]
            + ["--timeout", "20", "--json", str(out)],
            capture_output=True,
            text=True,
            env=env | {"PYTHONPATH": str(ROOT) + os.pathsep + env.get("PYTHONPATH", "")},
            timeout=120,
        )
    finally:
        for p in (plant, ctrl):
            p.stop()
    assert r.returncode == 0, r.stdout + r.stderr + ctrl.output()[-2000:]
    res = json.loads(out.read_text())
    assert [m["goal"] for m in res] == [0.6, 0.3]
    for m in res:
        assert not m["error"], m
        assert 0.5 * m["planned_s"] <= m["settling_s"] <= m["planned_s"] + 1.0, m
        assert abs(m["final_error_rad"]) < 1e-3, m
    assert res[1]["start"] == pytest.approx(0.6, abs=1e-12)  # from where the first move ended
    assert r.stdout.count("s after the move started") == 2, r.stdout
