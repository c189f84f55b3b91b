"""Any arm: `flexlink tune` with its defaults on an arm the package was not tuned for, within its
time budget, verified by `flexlink design`, settling within issue 11's bound on its 5-mode truth.
The payload arm of issue 11 (rho 1, l 1, EI 1, J0 0.1, m_p 0.1, J_p 0.005): before, `flexlink
design` refused it and one restart of the tuner found nothing (cost 25.7)."""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys
import time
from pathlib import Path

import pytest

from flexlink_control.core.resources import config_path
from flexlink_control.sim.loader import Setup, plant_params
from flexlink_control.sim.simulate import metrics

from cliutil import flexlink

#: The arms, as changes to config/physical/ (the paper's link: rho 0.5, l 1, EI 1, J0 0.002):
#: issue 11's payload arm (J 0.538 kg m^2, first mode 1.0 Hz) and a short, stiff, light bare
#: link (J 0.0226 kg m^2, first mode 14.0 Hz).
ARMS = {
    "payload": {"rho": "1.0", "J0": "0.1", "m_p": "0.1", "J_p": "0.005"},
    "stiff": {"rho": "0.3", "length": "0.6", "EI": "2.0", "J0": "0.001"},
}
PHYSICAL = {"rho": "0.5", "length": "1.0", "EI": "1.0", "J0": "0.002", "m_p": "0.0", "J_p": "0.0"}


def _arm_file(src, dst, arm, drop=()):
    s = src.read_text()
    for k, v in arm.items():
        line = f"      {k}: {PHYSICAL[k]}\n"
        assert line in s, (src, k)
        s = s.replace(line, f"      {k}: {v}\n")
    for d in drop:
        s = s.replace(d, "")
    dst.write_text(s)
    return dst


#: The shipped designs of issue 11's arms (each tuned with `flexlink tune`'s defaults), with the
#: settling time measured when they were tuned [s] (docs/design.md, "Any arm").
SHIPPED = {
    "physical": 1.088,
    "practice_arm": 1.568,
    "payload_arm": 2.364,
    "stiff_arm": 0.464,
}


def _bound(md) -> float:
    """Issue 11's bound 2 T_rigid + 2 T_1, T_rigid = 2 sqrt(pi/8 J / u_max) (u_max 0.5 N m)."""
    return 2 * 2 * math.sqrt(math.pi / 8 * md.J / 0.5) + 2 * 2 * math.pi / md.omega[0]


@pytest.mark.parametrize("arm", list(SHIPPED))
def test_shipped_arm_design_verifies_and_settles_within_the_bound(arm):
    """config/<arm>/fo_smc.yaml: `flexlink design` accepts it and the regulation on the arm's
    5-mode truth (config/<arm>/plant_sim.yaml) stays within 1 mrad of pi/4 from no later than
    2 T_rigid + 2 T_1."""
    ctrl, plant = config_path(f"{arm}/fo_smc.yaml"), config_path(f"{arm}/plant_sim.yaml")
    d = flexlink("design", str(ctrl), "--json")
    assert d.returncode == 0, d.stderr
    assert json.loads(d.stdout)["spectral_radius_truth"] < 1.0
    x0 = plant_params(plant)["initial_state"]
    # the move of the bound, pi/8 -> pi/4 (the practice arm's file starts at rest at 0)
    over = {} if x0[0] == pytest.approx(math.pi / 8) else {"initial_state": [math.pi / 8]}
    s = Setup.from_files(ctrl, plant, scenario="regulation", plant_overrides=over)
    m = metrics(s.run(6.0))
    assert m["settling_time_1mrad"] <= _bound(s.plant.modal), m
    if SHIPPED[arm] is not None:
        assert m["settling_time_1mrad"] == pytest.approx(SHIPPED[arm], abs=0.01)


def _arm_files(d, arm):
    ctrl = _arm_file(
        config_path("physical/fo_smc.yaml"),
        d / "arm.yaml",
        arm,
        drop=[
            "      require_friction_stable: true  # and with every viscous hub damping (no "
            "friction hunting)\n"
        ],
    )
    plant = _arm_file(config_path("physical/plant_sim.yaml"), d / "arm_plant.yaml", arm)
    return ctrl, plant


#: The tunes' budget [s]: the default tune's options with 60 s in place of the default 170 s
#: (measured: the same settling times as with 170 s on these arms; the suite's time is kept)
TUNE_BUDGET = 60


@pytest.fixture(scope="module")
def default_tunes(tmp_path_factory):
    """Every arm's default tune, all at once (each tune is one process on one core: side by
    side on two cores they take the time of one)."""
    env = dict(os.environ)
    env["PYTHONPATH"] = (
        str(Path(__file__).resolve().parents[2]) + os.pathsep + env.get("PYTHONPATH", "")
    )
    runs = {}
    for name, arm in ARMS.items():
        d = tmp_path_factory.mktemp(name)
        ctrl, plant = _arm_files(d, arm)
        out = d / "tuned.yaml"
        cmd = [sys.executable, "-m", "flexlink_control.cli", "tune", str(ctrl), "--out", str(out)]
        cmd += ["--time-budget", str(TUNE_BUDGET)]
        log = (d / "tune.log").open("w")
        p = subprocess.Popen(cmd, stdout=log, stderr=subprocess.STDOUT, env=env)
        runs[name] = (p, log, time.monotonic(), ctrl, plant, out, d / "tune.log")
    done = {}
    for name, (p, log, t0, ctrl, plant, out, log_path) in runs.items():
        rc = p.wait(timeout=600)
        log.close()
        done[name] = {
            "rc": rc,
            "wall": time.monotonic() - t0,
            "ctrl": ctrl,
            "plant": plant,
            "out": out,
            "log": log_path.read_text(),
        }
    return done


@pytest.mark.slow  # one tune per arm, side by side: about a minute
@pytest.mark.parametrize("name", list(ARMS))
def test_default_tune_of_another_arm(default_tunes, name):
    """The tune with its default options (a 60 s budget) of arms unlike the shipped ones
    verifies and settles within issue 11's bound. Measured with the 170 s default: payload arm
    2.364 s against the bound 4.59 s, stiff arm 0.464 s against 0.676 s; with 60 s both pass."""
    arm = ARMS[name]
    run = default_tunes[name]
    ctrl, plant, out = run["ctrl"], run["plant"], run["out"]
    assert f"J0: {arm['J0']}" in ctrl.read_text() and f"J0: {arm['J0']}" in plant.read_text()
    assert run["rc"] == 0, run["log"]
    # the budget plus loading and the final verification (the tunes run side by side; they end
    # when the later one does)
    assert run["wall"] < TUNE_BUDGET + 10 + 30
    d = flexlink("design", str(out), "--json")
    assert d.returncode == 0, d.stderr
    assert json.loads(d.stdout)["spectral_radius_truth"] < 1.0
    s = Setup.from_files(out, plant)
    bound = _bound(s.plant.modal)
    m = metrics(s.run(6.0))
    assert m["settling_time_1mrad"] <= bound, (m, bound)
    assert plant_params(plant)["model.J0"] == float(arm["J0"])
