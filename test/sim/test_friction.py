"""Hub friction and the loop: the friction scan (the closed loop with viscous hub damping c added,
``design.hub_damping_scan``) against the simulated plant, and the describing-function argument
that makes it predict hunting under Coulomb friction (docs/design.md, "Hub friction")."""

from __future__ import annotations

import numpy as np
import pytest
from scipy import optimize

from flexlink_control.core.config import ControllerConfig
from flexlink_control.core.design import closed_loop_matrix, spectral_radius
from flexlink_control.core.model import state_space
from flexlink_control.core.resources import config_path
from flexlink_control.sim.loader import Setup, controller_params
from flexlink_control.sim.plant import Friction, Plant

PAPER = config_path("fo_smc_paper.yaml")


@pytest.fixture(scope="module")
def setup():
    return Setup.from_files(PAPER)


def truth(setup):
    return state_space(setup.config.model.modal(5), 5)


def rho_with_damping(setup, c):
    m = truth(setup).with_hub_damping(c)
    return spectral_radius(
        closed_loop_matrix(setup.design.observer, *m.discretize(setup.config.dt), m.C)
    )


def test_hub_damping_is_the_plants_viscous_friction(setup):
    # The scan's model and the simulated plant's viscous friction are one matrix.
    md = setup.config.model.modal(5)
    p = Plant(md, 1e-3, np.zeros(12), friction=Friction(viscous=0.3))
    np.testing.assert_allclose(p.Ad, truth(setup).with_hub_damping(0.3).discretize(1e-3)[0])
    # and hub_velocity_row reads theta_c' (C's hub row on the velocities)
    x = np.arange(12.0)
    ss = truth(setup)
    assert ss.hub_velocity_row() @ x == pytest.approx(ss.C[0, :6] @ x[6:])


def test_scan_flags_the_papers_design(setup):
    scan = setup.design.friction_scan
    assert not scan.stable
    assert min(scan.unstable_damping) < 0.1 < 1.0 < max(scan.unstable_damping)
    assert setup.design.report()["hub_friction_scan"]["hunting_predicted"] is True


@pytest.mark.parametrize("c, settles", [(0.01, True), (0.3, False)])
def test_scan_agrees_with_the_simulated_viscous_plant(setup, c, settles):
    # A linear check of the scan: viscous hub friction 0.01 N m s/rad (scan: stable) settles;
    # 0.3 (scan: spectral radius 1.0009) never does.
    assert bool(rho_with_damping(setup, c) < 1.0) is settles
    tr = Setup.from_files(PAPER, plant_overrides={"friction.viscous": c}).run(10.0)
    late = tr.t >= 8.0
    err = np.max(np.abs(tr.tip_true[late] - tr.theta_d[late]))
    assert bool(err < 1e-3) is settles


def test_describing_function_predicts_the_hunting(setup):
    # Coulomb friction F sgn(w) on a hub swinging at speed amplitude W acts like viscous damping
    # 4 F / (pi W): from 0 to infinity as W varies. Where the scan's loop crosses the unit circle
    # (c* about 0.06 N m s/rad for this design) the limit cycle is predicted, at the frequency
    # of the crossing eigenvalue (1.22 Hz); simulated with Coulomb 0.02 N m: 1.33 Hz.
    cstar = optimize.brentq(lambda c: rho_with_damping(setup, c) - 1.0, 0.005, 0.2)
    m = truth(setup).with_hub_damping(cstar)
    e = np.linalg.eigvals(
        closed_loop_matrix(setup.design.observer, *m.discretize(setup.config.dt), m.C)
    )
    predicted = abs(np.angle(e[np.argmax(np.abs(e))])) / setup.config.dt / (2 * np.pi)
    tr = Setup.from_files(PAPER, plant_overrides={"friction.coulomb": 0.02}).run(8.0)
    w = np.diff(tr.theta_c[tr.t >= 4.0]) / setup.config.dt
    spec = np.abs(np.fft.rfft(w - w.mean()))
    simulated = np.fft.rfftfreq(w.size, setup.config.dt)[np.argmax(spec)]
    assert simulated == pytest.approx(predicted, rel=0.15)
    assert np.max(np.abs(tr.tip_true[-1000:] - tr.theta_d[-1000:])) > 5e-4  # it does hunt


def test_the_papers_surface_itself_is_not_friction_robust(setup):
    # Why no observer fixes it: the full-state law u = F1 x of the paper's surface (no observer)
    # on its own design model is unstable once the hub damping passes about 1.1 N m s/rad.
    d = setup.design
    for c, stable in [(0.3, True), (3.0, False), (100.0, False)]:
        m = d.design_model.with_hub_damping(c)
        assert bool(np.max(np.linalg.eigvals(m.A + m.B @ d.F[:1]).real) < 0.0) is stable, c


def test_require_friction_stable_refuses_it():
    p = controller_params(PAPER)
    p["verify.require_friction_stable"] = True
    from flexlink_control.core.assembly import build_design
    from flexlink_control.core.errors import DesignError

    with pytest.raises(DesignError, match="hub damping .* hunt"):
        build_design(ControllerConfig.from_params(p))
