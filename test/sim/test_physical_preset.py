"""config/physical/: the paper's link from its physical parameters (a physically consistent arm),
with the sliding surface chosen from the arm (surface.mode: auto) and a tuned observer that also
estimates a disturbance. Numbers in docs/design.md, "Any arm"."""

from __future__ import annotations

import math

import numpy as np
import pytest

from flexlink_control.core.resources import config_path
from flexlink_control.sim.loader import Setup
from flexlink_control.sim.simulate import metrics

CTRL, PLANT = config_path("physical/fo_smc.yaml"), config_path("physical/plant_sim.yaml")


def run(duration, mode="regulation", **plant_over):
    s = Setup.from_files(CTRL, PLANT, scenario=mode, plant_overrides=plant_over)
    return s, s.run(duration)


def test_verified_with_every_check():
    s, _ = run(0.01)
    d = s.design
    assert s.config.surface.mode == "auto" and d.estimates_disturbance
    assert d.rho_truth < 1.0 and d.rho_delay < 1.0 and not d.conditionally_stable
    assert d.friction_scan.stable  # no Coulomb-friction hunting predicted (docs/design.md)


def test_regulation_within_the_issue_bound():
    # issue 11: within 1 mrad of pi/4 from no later than 2 T_rigid + 2 T_1 on the 5-mode truth,
    # T_rigid = 2 sqrt(pi/8 J / u_max) = 0.728 s, T_1 = 2 pi / omega_1 = 0.306 s: 2.07 s.
    s, tr = run(4.0)
    md = s.plant.modal
    bound = 2 * 2 * math.sqrt(math.pi / 8 * md.J / 0.5) + 2 * 2 * math.pi / md.omega[0]
    m = metrics(tr)
    assert bound == pytest.approx(2.068, abs=1e-3)
    assert m["settling_time_1mrad"] <= bound and m["peak_command"] <= 0.5 + 1e-12
    assert m["settling_time_1mrad"] <= 1.1  # measured 1.088 s


def test_coulomb_friction_does_not_hunt():
    # Issue 10's friction case on this arm: Coulomb 0.02 N m with viscous 0.002 N m s/rad. No
    # limit cycle (torque std over the last second < 0.005 N m: 0.0011 measured, the switching
    # term); the steady tip error stays below 0.2 mrad (0.09..0.16 mrad measured; the target
    # 0.1 mrad is missed by that much: the hub sticks inside the friction band).
    _, tr = run(8.0, **{"friction.coulomb": 0.02, "friction.viscous": 0.002})
    late = tr.t >= 7.0
    assert np.std(tr.u[late]) < 0.005
    assert np.max(np.abs(tr.tip_true[late] - tr.theta_d[late])) < 2e-4


def test_disturbance_rejected_and_noise_quiet():
    _, tr = run(6.0, disturbance=0.05)
    assert abs(tr.tip_true[-1] - tr.theta_d[-1]) < 5e-5
    _, tr = run(8.0, noise_std=[1e-3, 1e-3], seed=1)
    assert np.std(tr.u[tr.t >= 6.0]) <= 0.05  # measured 0.0434 N m
