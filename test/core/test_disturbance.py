"""Disturbance rejection and a quiet torque: the observer estimates a matched constant
disturbance (design model augmented with d' = 0), the law cancels it, and N, L were tuned with
the torque noise in the cost (config/fo_smc.yaml, the shipped default; docs/design.md). The
targets are issue 10's."""

from __future__ import annotations

import numpy as np
import pytest

from flexlink_control.core.assembly import build_design
from flexlink_control.core.design import GAIN_GRID, closed_loop_matrix, spectral_radius
from flexlink_control.core.resources import config_path
from flexlink_control.sim.loader import Setup, controller_params
from flexlink_control.sim.simulate import metrics
from flexlink_control.tools.tuning import _discrete_plant, _gain_truths, disturbance_offset

CFG = config_path("fo_smc.yaml")


@pytest.fixture(scope="module")
def design():
    return build_design(controller_params(CFG))


def run(mode, duration, **plant_over):
    tr = Setup.from_files(CFG, scenario=mode, plant_overrides=plant_over).run(duration)
    return tr, metrics(tr)


def test_design_is_verified_on_the_augmented_model(design):
    assert design.estimates_disturbance and design.observer.order == 7 - 2
    assert design.verification.failures() == []
    assert design.rho_truth < 1.0 and design.rho_delay < 1.0


def test_no_steady_offset_per_newton_metre(design):
    # The linear steady state with a constant input disturbance: the shipped observer leaves
    # 0.109 rad per N m (1.09 mrad per 0.01 N m, docs/design.md); this one none.
    truth = _discrete_plant(design_truth(design), design.dt)
    assert abs(disturbance_offset(design.observer, *truth)) < 1e-9


def design_truth(design):
    from flexlink_control.core.parameters.config import ControllerConfig

    return ControllerConfig.from_params(controller_params(CFG)).model.modal(5)


def test_robust_as_the_paper_only_design(design):
    md = design_truth(design)
    for s in (0.9, 0.95, 1.0, 1.05, 1.1):
        t = _discrete_plant(md.with_frequency_scale(s), design.dt)
        assert spectral_radius(closed_loop_matrix(design.observer, *t)) < 1.0, s
    for t in _gain_truths(md, design.dt, (0.02,)):  # every loop gain (saturation), zeta 0.02
        assert (
            max(spectral_radius(closed_loop_matrix(design.observer, *t, g)) for g in GAIN_GRID)
            < 1.0
        )


def test_constant_disturbance_rejected():
    # Issue target: 0.05 N m (10 % of u_max): steady tip error < 0.05 mrad, within 1 mrad by 1.5 s.
    tr, m = run("regulation", 6.0, disturbance=0.05)
    late = tr.t >= 4.0
    assert np.max(np.abs(tr.tip_true[late] - tr.theta_d[late])) < 5e-5
    assert m["settling_time_1mrad"] <= 1.5


def test_shipped_observer_cannot_reject_it():
    # The reference point: the same disturbance on the paper-only design leaves an offset.
    tr = Setup.from_files(
        config_path("fo_smc_paper.yaml"), plant_overrides={"disturbance": 0.05}
    ).run(6.0)
    assert abs(tr.tip_true[-1] - tr.theta_d[-1]) > 1e-3


@pytest.mark.parametrize(
    "mode, limit, duration", [("regulation", 1.3, 4.0), ("tracking", 1.5, 6.0)]
)
def test_nominal_performance_kept(mode, limit, duration):
    _, m = run(mode, duration)
    assert m["settling_time_1mrad"] <= limit and m["peak_command"] <= 0.5 + 1e-12


def test_friction_hunting_is_bounded():
    # Coulomb 0.02 N m and a little viscous friction on the hub. The target (tip error
    # < 0.1 mrad and no limit cycle: torque std < 0.005 N m over the last second) is NOT met by
    # this method: both designs hunt in a stick-slip limit cycle, this one +-1.48 mrad at 1.5 Hz
    # (torque std 0.025 N m), the shipped one +-1.47 mrad at 1 Hz (docs/design.md). What is
    # asserted is that the hunting stays bounded at that size.
    tr, _ = run("regulation", 10.0, **{"friction.coulomb": 0.02, "friction.viscous": 0.002})
    late = tr.t >= 8.0
    err = tr.tip_true[late] - tr.theta_d[late]
    assert np.max(np.abs(err)) < 2e-3 and np.std(tr.u[late]) < 0.04


@pytest.mark.parametrize("noise, limit", [(1e-3, 0.05), (1e-4, 0.01)])
def test_quiet_torque_under_sensor_noise(noise, limit):
    # Issue targets: white noise of 1 mrad on both angles, torque std <= 0.05 N m over the last
    # 2 s; 0.1 mrad, <= 0.01 N m (seed 1; measured 0.0426 and 0.0046 N m; the shipped design
    # 0.29 and 0.03 N m).
    tr, m = run("regulation", 8.0, noise_std=[noise, noise], seed=1)
    assert float(np.std(tr.u[tr.t >= 6.0])) <= limit
    assert m["settling_time_1mrad"] <= 1.3


def test_h2_gain_predicts_the_noise(design):
    # The tuning cost's noise term (H2 norm of the linear loop, python-control) against the
    # simulation above at 1 mrad: predicted 0.0432, simulated 0.0426 N m. (At 0.1 mrad the
    # switching term k2 sgn(sigma), left out of the linear loop, adds about 0.0015 N m in
    # quadrature: 0.0043 predicted, 0.0046 simulated.)
    tr, _ = run("regulation", 8.0, noise_std=[1e-3, 1e-3], seed=1)
    simulated = float(np.std(tr.u[tr.t >= 6.0]))
    assert design.noise.torque_std(1e-3) == pytest.approx(simulated, rel=0.05)
