"""Hub friction and the loop: the friction scan (the closed loop with viscous hub damping c added,
``design.hub_damping_scan``) against the simulated plant, and the describing-function argument
that makes it predict hunting under Coulomb friction (docs/design.md, "Hub friction")."""

from __future__ import annotations

import numpy as np
import pytest
from scipy import optimize

from flexlink_control.core.design import closed_loop_matrix, spectral_radius
from flexlink_control.core.model import state_space
from flexlink_control.core.parameters.config import ControllerConfig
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


def test_dither_table():
    from flexlink_control.core.laws.controller import dither_table

    assert dither_table(0.0, 100.0, 1000.0) is None
    d = dither_table(0.05, 100.0, 1000.0)
    assert d.size == 10 and d[0] == 0.0 and max(d) == pytest.approx(0.05 * np.sin(0.4 * np.pi))
    assert abs(d.sum()) < 1e-15  # no mean: the dither adds no torque on average
    assert dither_table(0.05, 130.0, 1000.0).size == 8  # a period in whole samples
    assert dither_table(0.05, 900.0, 1000.0).size == 2  # at least two


def test_the_observer_is_told_the_dither():
    """The dither is part of the command the observer is fed: on a frictionless arm the loop
    with it ends where the loop without it does (the 100 Hz ripple on the tip far below 1 mrad),
    and the command carries the dither's period."""
    base = Setup.from_files(PHYS, PHYS_PLANT).run(4.0, fast=True)
    dith = Setup.from_files(
        PHYS, PHYS_PLANT, controller_overrides={"control.dither_amplitude": 0.05}
    ).run(4.0, fast=True)
    late = base.t >= 3.0
    assert np.max(np.abs(dith.tip_true[late] - base.tip_true[late])) < 1e-5
    du = dith.u[late] - base.u[late]
    # the dither's rms and the law's answer to the hub's 100 Hz motion (about 10 % more)
    assert 0.95 < np.std(du) / (0.05 / np.sqrt(2)) < 1.2
    np.testing.assert_allclose(du[10:], du[:-10], atol=1e-4)  # 100 Hz: 10 samples


PHYS = config_path("physical/fo_smc.yaml")
PHYS_PLANT = config_path("physical/plant_sim.yaml")
#: issue 35's friction: Coulomb 0.02 N m, breakaway 0.03 N m on the hub
FRICTION = {"friction.coulomb": 0.02, "friction.stiction": 0.03}


def _from_rest_below(offset: float, dither: float) -> float:
    """The peak tip error [rad] over 8..9.5 s of the physical preset's regulation from rest
    ``offset`` rad below pi/4 with issue 35's friction, with a dither of ``dither`` N m."""
    init = [0.0] * 12
    init[0] = np.pi / 4 - offset
    s = Setup.from_files(
        PHYS,
        PHYS_PLANT,
        scenario="regulation",
        plant_overrides=dict(FRICTION, initial_state=init),
        controller_overrides={"control.dither_amplitude": dither},
    )
    tr = s.run(9.5, fast=True)
    late = tr.t >= 8.0
    return float(np.max(np.abs(tr.tip_true[late] - np.pi / 4)))


@pytest.mark.parametrize("offset", [0.005, 0.02, 0.05])
def test_a_dither_stops_the_friction_hunting_of_a_friction_stable_design(offset):
    """Issue 35: on the physical link with 0.02 N m Coulomb friction (0.03 breakaway) the
    shipped physical design hunts from rest near the target (+-2.8..4.8 mrad, not settled in
    8 s; docs/design.md). Its friction scan is stable for every viscous hub damping, so a dither
    above the breakaway (control.dither_amplitude 0.05 N m at 100 Hz), which makes the friction
    act on the slow motion like viscous damping, stops the hunting: within 1 mrad by 8 s."""
    assert Setup.from_files(PHYS, PHYS_PLANT).design.friction_scan.stable
    assert _from_rest_below(offset, 0.0) > 2e-3  # the hunting
    assert _from_rest_below(offset, 0.05) < 1e-3


def _settle_time_from_rest_below(
    offset: float, controller: dict, plant: dict, files=(PHYS, PHYS_PLANT)
) -> float:
    """Within 1 mrad from [s] (inf: not by the end) of a preset's 6 s regulation (the physical
    preset's unless ``files`` names another) from rest ``offset`` rad below pi/4."""
    from flexlink_control.sim.simulate import settling_time

    init = [0.0] * 12
    init[0] = np.pi / 4 - offset
    s = Setup.from_files(
        *files,
        scenario="regulation",
        plant_overrides=dict(plant, initial_state=init),
        controller_overrides=controller,
    )
    tr = s.run(6.0, fast=True)
    return settling_time(tr.t, np.abs(tr.tip_true - np.pi / 4), 1e-3)


@pytest.mark.parametrize("offset", [0.05, 0.39])
def test_friction_compensation_under_the_dither_keeps_the_frictionless_speed(offset):
    """Issue 35's speed target: with 0.02 N m of Coulomb friction (0.03 breakaway) a move
    settles within 1.5x the frictionless time. The dither alone stops the hunting but the
    disturbance estimate learns the sliding friction during the move and carries it past the
    target (2.58 / 2.94 s from 0.05 / 0.39 rad against 0.85 / 1.14 s frictionless). The
    compensation (the identified Coulomb friction, F (2/pi) asin(v / W) on the hub rate measured
    over a dither period, the observer fed the command without it) brings them back."""
    dith = {"control.dither_amplitude": 0.05}
    free = _settle_time_from_rest_below(offset, {}, {})
    alone = _settle_time_from_rest_below(offset, dith, FRICTION)
    comp = _settle_time_from_rest_below(
        offset, dict(dith, **{"control.friction_compensation": 0.02}), FRICTION
    )
    assert alone > 1.5 * free, (alone, free)
    assert comp <= 1.5 * free, (comp, free)


@pytest.mark.parametrize("offset", [0.005, 0.2])
def test_the_table1_arm_settles_with_friction_under_the_dither_and_its_compensation(offset):
    """Table 1's shipped design hunts with hub friction (its friction scan is unstable, the
    dither alone does not stop it: -0.98 mrad at the end from 0.02 rad below); with the dither
    and the arm's Coulomb friction compensated it settles within 1.5x the frictionless time
    (measured 1.00-1.03x from 0.005..0.6 rad on either side and X(0), docs/design.md)."""
    files = (config_path("fo_smc.yaml"), config_path("plant_sim.yaml"))
    dith = {"control.dither_amplitude": 0.05}
    free = _settle_time_from_rest_below(offset, {}, {}, files)
    alone = _settle_time_from_rest_below(offset, dith, FRICTION, files)
    comp = _settle_time_from_rest_below(
        offset, dict(dith, **{"control.friction_compensation": 0.02}), FRICTION, files
    )
    assert alone > 1.5 * free, (alone, free)
    assert comp <= 1.5 * free, (comp, free)


def test_friction_compensation_needs_a_dither_and_uses_the_truths_hub_rate():
    from flexlink_control.core.errors import ConfigError

    with pytest.raises(ConfigError, match="needs a dither"):
        Setup.from_files(
            PHYS, PHYS_PLANT, controller_overrides={"control.friction_compensation": 0.02}
        )
    s = Setup.from_files(
        PHYS,
        PHYS_PLANT,
        controller_overrides={
            "control.dither_amplitude": 0.05,
            "control.friction_compensation": 0.02,
        },
    )
    fc, n, w = s.controller.friction
    assert (fc, n) == (0.02, 10)
    # the hub's rate amplitude under 0.05 N m at 100 Hz on the 5-mode truth (the design's two
    # modes say 0.023): what the plant's hub does under the dither, frictionless, at rest
    tr = Setup.from_files(
        PHYS,
        PHYS_PLANT,
        controller_overrides={"control.dither_amplitude": 0.05},
    ).run(4.0)
    rate = np.diff(tr.theta_c[-1000:]) / 1e-3
    assert w == pytest.approx(0.0397, rel=0.01)
    assert 0.5 * w < 0.5 * (rate.max() - rate.min()) < 2.0 * w
