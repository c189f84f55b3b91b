"""The tip channel as a deflection relative to the hub (alpha = theta_t - theta_c, a strain gauge
calibrated to an angle, the Quanser convention): the same loop as an absolute tip angle without
noise; its noise and resolution act on alpha."""

from __future__ import annotations

import numpy as np
import pytest

from flexlink_control.sim.loader import Setup
from flexlink_control.sim.simulate import metrics, run_closed_loop, run_closed_loop_fast


def _setup(**plant):
    return Setup.from_files(plant_overrides=plant)


def test_noiseless_deflection_is_the_angle_loop():
    a = _setup().run(2.0)
    b = _setup(tip_signal="deflection").run(2.0)
    np.testing.assert_allclose(b.tip_true, a.tip_true, rtol=0, atol=1e-9)
    np.testing.assert_allclose(b.theta_t, a.theta_t, rtol=0, atol=1e-9)


@pytest.mark.parametrize(
    "over",
    [
        {"noise_std": [1e-4, 2e-4], "quantization": [1e-4, 1e-4], "seed": 3},
        {"friction.coulomb": 0.004, "noise_std": [1e-4, 1e-4], "delay": 0.5},
    ],
)
def test_fused_loop_matches_the_object_loop_with_a_deflection_sensor(over):
    s1, s2 = (_setup(tip_signal="deflection", **over) for _ in range(2))
    a = run_closed_loop(s1.controller, s1.plant, s1.reference, 2.0)
    b = run_closed_loop_fast(s2.controller, s2.plant, s2.reference, 2.0)
    for k in ("tip_true", "theta_t", "theta_c", "u"):
        np.testing.assert_allclose(getattr(b, k), getattr(a, k), rtol=0, atol=1e-9, err_msg=k)


def test_deflection_noise_and_resolution_act_on_alpha():
    """theta_t = theta_c + alpha as measured: its error is the hub's noise plus alpha's, std
    sqrt(s_c^2 + s_a^2); alpha itself is on the resolution grid."""
    sc, sa, q = 2e-4, 1e-4, 1e-5
    s = _setup(tip_signal="deflection", noise_std=[sc, sa], quantization=[q, q], seed=5)
    p = s.plant
    C = p.ss.C
    err, alphas = [], []
    for _ in range(20000):
        yc, yt = p.measure()
        err.append(yt - float(C[1] @ p.x))
        alphas.append(p.published(yc, yt)[1])
    assert np.std(err) == pytest.approx(np.hypot(sc, sa), rel=0.03)
    a = np.asarray(alphas) / q
    np.testing.assert_allclose(a, np.round(a), rtol=0, atol=1e-6)  # on the grid of q
    with pytest.raises(Exception, match="tip_signal"):
        _setup(tip_signal="strain")


# ----------------------------------------------------------------------------- root strain


def _physical_modes(n=5):
    from flexlink_control.core.parameters.config import PlantConfig
    from flexlink_control.core.resources import config_path
    from flexlink_control.sim.loader import plant_params

    return PlantConfig.coerce(plant_params(config_path("physical/plant_sim.yaml"))).model.modal(n)


def test_root_strain_row_is_the_curvature_at_the_hub_calibrated_on_mode_1():
    """c_i is proportional to phi_i''(0), the mode's curvature at the root (computed from the
    mode shapes, not from the boundary condition the row uses), and the first mode reads as its
    deflection alpha = theta_t - theta_c."""
    from flexlink_control.core.model import mode_shape, root_strain_row

    md = _physical_modes()
    c = root_strain_row(md)
    curv = np.array([mode_shape(md, i, np.array([0.0]), order=2)[0] for i in range(md.nmodes)])
    np.testing.assert_allclose(c / c[0], curv / curv[0], rtol=1e-6)
    assert c[0] == pytest.approx(md.phi_tip[0] / md.length - md.phi_prime_0[0], rel=1e-12)
    assert abs(c[1]) > abs(md.phi_tip[1] / md.length - md.phi_prime_0[1])  # more strain per alpha


def test_root_strain_plant_measures_the_strain_and_keeps_the_tip_angle():
    from dataclasses import replace

    from flexlink_control.core.model import root_strain_row, state_space
    from flexlink_control.sim.plant import Plant

    md = _physical_modes()
    x0 = [0.1, 0.003, -0.001, 0.0005]
    p = Plant(md, 1e-3, x0, tip_signal="root_strain")
    yc, ys = p.measure()
    q = np.asarray(x0[1:])
    assert ys == pytest.approx(float(root_strain_row(md)[:3] @ q), rel=1e-12)
    ss = state_space(md)  # the angle model: the same hub, the tip angle
    assert p.truth().theta_t == pytest.approx(float(ss.C[1] @ p.x), rel=1e-12)
    assert yc == pytest.approx(float(ss.C[0] @ p.x), rel=1e-12)
    assert p.published(yc, ys) == (yc, ys)  # the strain is published as measured
    # the model's tip row is the tip angle whatever the channel measures
    sr = state_space(replace(md, tip_sensor="root_strain"))
    np.testing.assert_array_equal(sr.tip_row, ss.C[1])
    np.testing.assert_array_equal(sr.with_input_disturbance().tip_row[:-1], ss.C[1])


def test_rest_state_map_holds_for_either_tip_channel():
    """The least-deflection rest state reproduces the measurement it came from, for a tip angle
    and for a root strain (the tip channel without the rigid angle)."""
    from dataclasses import replace

    from flexlink_control.core.design import rest_state_map
    from flexlink_control.core.model import state_space

    md = _physical_modes(3)
    rng = np.random.default_rng(0)
    for sensor in ("angle", "root_strain"):
        C = state_space(replace(md, tip_sensor=sensor)).C
        M = rest_state_map(C)
        for _ in range(5):
            y = rng.standard_normal(2)
            np.testing.assert_allclose(C @ (M @ y), y, atol=1e-12)


def test_paper_arm_with_a_root_strain_gauge():
    """Target (issue 24): the paper's arm with the root-strain output has a verified design
    (config/paper_root_strain/: 3 design modes, observer order 7, the strain row in C) and
    regulates no slower than 1.2 x the tip-angle design, on a truth of the modes it models
    (measured 1.155 against 1.105 s). Against the 5-mode truth the target is missed: 2.40 s
    against 1.11 s, the unmodelled modes' strain (40 to 1654 times their tip deflection's weight)
    is observation spillover; this records that it still settles, and how the miss arises."""
    from flexlink_control.core.resources import config_path

    c, p = (
        config_path("paper_root_strain/fo_smc.yaml"),
        config_path("paper_root_strain/plant_sim.yaml"),
    )
    x0 = {"initial_state": [np.pi / 8]}
    t = {}
    for modes in (3, 5):
        ang = Setup.from_files(plant_overrides={"model.modes": modes, **x0})
        rs = Setup.from_files(c, p, plant_overrides={"model.modes": modes, **x0})
        assert rs.plant.ss.C[1, 0] == 0.0 and rs.design.observer.order == 7
        t[modes] = [metrics(s.run(5.0, fast=True))["settling_time_1mrad"] for s in (ang, rs)]
    assert t[3][1] <= 1.2 * t[3][0], t
    assert np.isfinite(t[5][1]) and t[5][1] < 3.0, t
    assert t[5][1] > 1.2 * t[5][0], t  # the miss is real: if this fails, update the docs


@pytest.mark.parametrize("over", [{"noise_std": [1e-4, 2e-4], "seed": 4}, {"delay": 0.5}])
def test_fused_loop_matches_the_object_loop_with_a_root_strain_gauge(over):
    from flexlink_control.core.resources import config_path

    files = (
        config_path("paper_root_strain/fo_smc.yaml"),
        config_path("paper_root_strain/plant_sim.yaml"),
    )
    s1, s2 = (Setup.from_files(*files, plant_overrides=over) for _ in range(2))
    a = run_closed_loop(s1.controller, s1.plant, s1.reference, 1.5)
    b = run_closed_loop_fast(s2.controller, s2.plant, s2.reference, 1.5)
    for k in ("tip_true", "theta_t", "theta_c", "u"):
        np.testing.assert_allclose(getattr(b, k), getattr(a, k), rtol=0, atol=1e-9, err_msg=k)
    assert np.abs(a.theta_t - a.tip_true).max() > 1e-3  # the channel is a strain, not the tip


# ----------------------------------------------------------------------- tip accelerometer


def test_accelerometer_reads_the_tip_acceleration_with_the_command_in_it():
    """tip_signal tip_acceleration: the channel is l theta_t'' just before the sample (against
    the second difference of the true tip angle, whose truncation error is of the order of
    (omega dt)^2 / 12), and a change of the command shows at once by D = l t' B."""
    from flexlink_control.sim.plant import Friction, Plant

    md = _physical_modes()
    p = Plant(md, 1e-3, [0.3, 0.002, 0.001, 0.0005], tip_signal="tip_acceleration")
    tips, reads = [], []
    for _ in range(400):
        reads.append(p.measure()[1])
        tips.append(p.truth().theta_t)
        p.step(0.2)
    tips, reads = np.asarray(tips), np.asarray(reads)
    fd = md.length * (tips[2:] - 2 * tips[1:-1] + tips[:-2]) / 1e-6
    assert np.abs(fd[5:] - reads[6:-1]).max() < 5e-3 * np.abs(reads[6:]).max()
    D = p.ss.feedthrough
    assert D != 0.0  # (negative here: the tip first moves against the torque)
    before = p.measure()[1]
    p.torque = 0.5  # the torque of the period just ended (what the sensor feels at t_k^-)
    assert p.measure()[1] - before == pytest.approx(D * (0.5 - 0.2), rel=1e-9)
    with pytest.raises(Exception, match="Coulomb"):
        Plant(md, 1e-3, tip_signal="tip_acceleration", friction=Friction(coulomb=0.01))


def test_accelerometer_model_and_its_disturbance_row():
    """The model's tip row is l t' A (t' the tip angle's rate row), the feedthrough l t' B; with
    the input disturbance state the disturbance accelerates the tip as the command does; hub
    damping changes the reading as it changes A."""
    from dataclasses import replace

    from flexlink_control.core.model import state_space

    md = replace(_physical_modes(3), tip_sensor="tip_acceleration")
    ss = state_space(md)
    ang = state_space(replace(md, tip_sensor="angle"))
    tv = ss.tip_rate_row()
    np.testing.assert_allclose(ss.C[1], md.length * tv @ ss.A, atol=1e-12)
    np.testing.assert_array_equal(ss.tip_row, ang.C[1])
    aug = ss.with_input_disturbance()
    assert aug.C[1, -1] == pytest.approx(ss.feedthrough)
    damped = ss.with_hub_damping(0.3)
    np.testing.assert_allclose(damped.C[1], md.length * tv @ damped.A, atol=1e-12)
