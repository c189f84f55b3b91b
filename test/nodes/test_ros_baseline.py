"""The baseline node: each law in lockstep against plant_sim reproduces the offline closed loop
(flexlink compare's run) and the node refuses what it cannot run."""

from __future__ import annotations

import json

import numpy as np
import pytest

pytest.importorskip("rclpy")

from flexlink_control.sim.loader import Setup  # noqa: E402
from flexlink_control.sim.simulate import run_closed_loop  # noqa: E402
from flexlink_control.tools.compare import load_baselines  # noqa: E402
from flexlink_control.tools.compare.run import _law  # noqa: E402

from rosutil import CONFIG, new_domain_id, node_cmd, processes  # noqa: E402

BASELINE = "flexlink_control.nodes.baseline"
PLANT = "flexlink_sim.node"
DURATION = 1.0


def _offline_final_state(law: str) -> np.ndarray:
    s = Setup.from_files(scenario="regulation")
    ctrl = _law(law, s, load_baselines(CONFIG / "baselines.yaml").get(law))
    s.plant.reset()
    run_closed_loop(ctrl, s.plant, s.reference, DURATION)
    return s.plant.x.copy()


def _lockstep(tmp_path, baseline_over: dict) -> tuple[str, np.ndarray]:
    """The baseline node (``baseline_over`` over the shipped baselines file, sim time) against
    plant_sim in lockstep for DURATION: (the node's output, the plant's final state)."""
    stats = tmp_path / "stats.json"
    with processes(
        (
            "ctrl",
            node_cmd(
                BASELINE,
                CONFIG / "baselines.yaml",
                overrides={"use_sim_time": "true", **baseline_over},
            ),
        ),
        (
            "plant",
            node_cmd(
                PLANT,
                CONFIG / "plant_sim.yaml",
                overrides={"timing": "lockstep", "duration": DURATION, "stats_file": stats},
            ),
        ),
        domain_id=new_domain_id(),
        tmp=tmp_path,
    ) as procs:
        assert procs["plant"].wait(120) == 0, procs["plant"].output() + procs["ctrl"].output()
        out = procs["ctrl"].output()
    return out, np.array(json.loads(stats.read_text())["final_state"])


@pytest.mark.parametrize("law", ["pd", "pd_zv", "pd_zvd", "lqg"])
def test_each_law_in_lockstep_is_the_offline_loop(tmp_path, law):
    out, x = _lockstep(tmp_path, {"law": law})
    assert f"law {law} " in out
    np.testing.assert_allclose(x, _offline_final_state(law), rtol=0, atol=1e-9)


def test_full_state_smc_is_refused_by_the_node(tmp_path):
    """It needs the true state: the node refuses it in one line, exit 1 (a fatal start)."""
    import subprocess

    from rosutil import ros_env

    r = subprocess.run(
        node_cmd(BASELINE, CONFIG / "baselines.yaml", overrides={"law": "smc_full_state"}),
        env=ros_env(new_domain_id()),
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert r.returncode == 1
    assert "parameter law = 'smc_full_state' is refused" in r.stdout + r.stderr


def test_planned_move_plus_pd_in_the_node_is_the_offline_loop(tmp_path):
    """law plan_pd: the plan of the controller file's reference.plan_file (flexlink plan), its
    torque plus the tuned PD on the deviation, in lockstep, is the offline loop to 1e-9."""
    from flexlink_control.cli import main as cli_main

    plan = tmp_path / "plan.json"
    assert cli_main(["plan", "--out", str(plan), "--quiet", "--no-figures"]) == 0
    ctrl_file = tmp_path / "fo_smc.yaml"
    ctrl_file.write_text(
        (CONFIG / "fo_smc.yaml").read_text() + f"\n/**:\n  ros__parameters:\n"
        f"    reference:\n      plan_file: {plan}\n"
    )
    out, x = _lockstep(tmp_path, {"law": "plan_pd", "controller_file": ctrl_file})
    assert "law plan_pd " in out, out
    s = Setup.from_files(
        ctrl_file, scenario="regulation", controller_overrides={"reference.plan_file": str(plan)}
    )
    law = _law("plan_pd", s, load_baselines(CONFIG / "baselines.yaml").get("plan_pd"))
    s.plant.reset()
    run_closed_loop(law, s.plant, s.reference, DURATION)
    np.testing.assert_allclose(x, s.plant.x, rtol=0, atol=1e-9)
