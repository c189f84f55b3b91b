"""The identification path through the nodes: excite + plant_sim (lockstep) + flexlink record,
then flexlink identify on the bag. The end-to-end path on to tune, design, robustness and the
closed loop is docs/your-arm.md run as written (test_docs_check.py, slow tier).

The arm was never seen by the package (physical parameters unlike the paper's: a payload, a
heavier hub, another stiffness): rho 0.8 kg/m, l 0.9 m, EI 2.5 N m^2, J0 0.01 kg m^2,
m_p 0.05 kg, zeta 0.02, 5 modes, sensor noise 1e-5 rad.
"""

from __future__ import annotations

import json
import signal
import subprocess
import time

import numpy as np
import pytest

pytest.importorskip("rclpy")

from flexlink_control.core.model import PhysicalParams, compute_modes  # noqa: E402
from flexlink_control.core.params import dump_params_file, load_params_file  # noqa: E402

from rosutil import (  # noqa: E402
    CONFIG,
    FLEXLINK,
    Proc,
    new_domain_id,
    node_cmd,
    ros_env,
    start_recorder,
)

ARM = dict(rho=0.8, length=0.9, EI=2.5, J0=0.01, m_p=0.05, J_p=0.0, zeta=0.02)
PRACTICE = CONFIG / "practice_arm" / "plant_sim.yaml"
EXCITE_S = 12.0  # test torque; 1 s hold before, 2 s after


def _arm_plant_file(tmp, **over):
    """config/practice_arm/plant_sim.yaml (the arm above), with overrides."""
    p = load_params_file(PRACTICE, "plant_sim")
    assert {k: p[f"model.{k}"] for k in ARM} == ARM  # the docstring's arm
    p.update(over)
    f = tmp / "arm_plant.yaml"
    f.write_text(dump_params_file(p, "plant_sim"))
    return f


@pytest.fixture(scope="module")
def recorded(tmp_path_factory):
    """One excitation run recorded to a bag: (bag, excite log, plant log, tmp dir)."""
    tmp = tmp_path_factory.mktemp("identify")
    env = ros_env(new_domain_id())
    bag = tmp / "bag"
    total = 1.0 + EXCITE_S + 2.0
    ex = Proc(
        node_cmd(
            "flexlink_control.nodes.excite",
            CONFIG / "excite.yaml",
            overrides={"use_sim_time": "true", "excite.duration": EXCITE_S},
        ),
        env,
        tmp / "excite.log",
    )
    plant = None
    rec = None
    try:
        rec = start_recorder(
            bag,
            env,
            tmp / "record.log",
            *("--wait-publishers", "/effort_controller/commands"),
            *("--topics", "/joint_states", "/effort_controller/commands"),
        )
        plant = Proc(
            node_cmd(
                "flexlink_sim.node",
                CONFIG / "plant_sim.yaml",
                _arm_plant_file(tmp),
                overrides={
                    "timing": "lockstep",
                    "duration": total,
                    "min_subscribers": 2,
                    "wait_for_controller": 30.0,
                },
            ),
            env,
            tmp / "plant.log",
        )
        assert plant.wait(600) == 0, plant.output()
        assert ex.wait(30) == 0, ex.output()  # the excite node ends by itself
        time.sleep(1.0)
    finally:
        if rec is not None:
            rec.stop(signal.SIGINT)
        ex.stop()
        if plant is not None:
            plant.stop()
    return bag, ex.output(), tmp


def _rel(a, b):
    return np.abs(np.asarray(a) - np.asarray(b)) / np.abs(np.asarray(b))


def test_excite_node_runs_its_sequence_and_stops(recorded):
    _, log, _ = recorded
    assert "excitation finished after 15000 samples (15.000 s)" in log
    assert "0 measurements rejected, 0 watchdog trips" in log


def test_identify_from_the_bag(recorded):
    bag, _, tmp = recorded
    out = tmp / "model.yaml"
    r = subprocess.run(
        [*FLEXLINK, "identify", str(bag), "--modes", "3", "--length", "0.9", "--out", str(out)]
        + ["--json", "--configs", str(tmp / "arm")],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert r.returncode == 0, r.stderr
    doc = json.loads(r.stdout)
    truth = compute_modes(PhysicalParams(**ARM), 5)
    assert doc["recording"]["pairing"].startswith("measured")  # plant_sim reports its effort
    assert doc["recording"]["unanswered"] == 0
    assert np.all(_rel(doc["omega"], truth.omega[:3]) < 0.005)
    assert _rel(doc["J"], truth.J) < 0.01
    assert np.all(_rel(doc["phi_prime_0"], truth.phi_prime_0[:3]) < 0.03)
    assert np.all(_rel(doc["phi_tip"], truth.phi_tip[:3]) < 0.03)
    assert np.all(_rel(doc["zeta"], 0.02) < 0.2)


FRICTION = {"friction.coulomb": 0.006, "friction.stiction": 0.009, "quantization": [5e-4, 5e-4]}


def _friction_length(plant_file) -> float:
    """The friction experiment's length on this arm [s], from the offline loop (lockstep runs
    it exactly: plant_sim can then end with it)."""
    from flexlink_control.core.laws.excitation import ExcitationConfig
    from flexlink_control.core.laws.frictiontest import FrictionTest
    from flexlink_control.sim.loader import Setup

    s = Setup.from_files(CONFIG / "fo_smc.yaml", plant_file)
    p = load_params_file(CONFIG / "excite_friction.yaml", "excite")
    cfg = ExcitationConfig.from_params(p)
    law = FrictionTest(cfg, s.plant.dt)
    s.plant.reset()
    while not law.finished:
        yc, yt = s.plant.measure()
        s.plant.step(law.step(yc, yt).u_applied)
    return law.k * s.plant.dt


def test_the_friction_experiment_through_the_nodes(recorded):
    """excite with config/excite_friction.yaml on the arm above with hub friction (Coulomb
    0.006 N m, stiction 0.009, a 0.5 mrad encoder on both angles: an arm the experiment was not
    tuned on), recorded, then ``flexlink identify BAG --friction FRICTION_BAG``: the hub's
    Coulomb level within 15 % and its breakaway within 25 % (issue 43's targets) in the arm's
    plant_sim.yaml."""
    bag, _, tmp = recorded
    env = ros_env(new_domain_id())
    fbag = tmp / "friction_bag"
    plant_file = _arm_plant_file(tmp, **FRICTION)
    total = _friction_length(plant_file)
    ex = Proc(
        node_cmd(
            "flexlink_control.nodes.excite",
            CONFIG / "excite_friction.yaml",
            overrides={"use_sim_time": "true"},
        ),
        env,
        tmp / "excite_friction.log",
    )
    plant = rec = None
    try:
        rec = start_recorder(
            fbag,
            env,
            tmp / "record_friction.log",
            *("--wait-publishers", "/effort_controller/commands"),
            *("--topics", "/joint_states", "/effort_controller/commands"),
        )
        plant = Proc(
            node_cmd(
                "flexlink_sim.node",
                CONFIG / "plant_sim.yaml",
                plant_file,
                overrides={
                    "timing": "lockstep",
                    "duration": total,
                    "min_subscribers": 2,
                    "wait_for_controller": 30.0,
                },
            ),
            env,
            tmp / "plant_friction.log",
        )
        assert plant.wait(900) == 0, plant.output()
        assert ex.wait(30) == 0, ex.output()  # the experiment ends by itself
        time.sleep(1.0)
    finally:
        if rec is not None:
            rec.stop(signal.SIGINT)
        ex.stop()
        if plant is not None:
            plant.stop()
    assert "friction experiment: 2 breakaway ramps each way" in ex.output(), ex.output()
    r = subprocess.run(
        [*FLEXLINK, "identify", str(bag), "--modes", "3", "--length", "0.9"]
        + ["--out", str(tmp / "fmodel.yaml"), "--configs", str(tmp / "farm")]
        + ["--friction", str(fbag)],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert r.returncode == 0, r.stderr
    p = load_params_file(tmp / "farm" / "plant_sim.yaml", "plant_sim")
    assert p["friction.coulomb"] == pytest.approx(0.006, rel=0.15), r.stderr
    assert p["friction.stiction"] == pytest.approx(0.009, rel=0.25), r.stderr
