"""A voltage-driven geared DC motor (actuator.type dc_motor) and the rotary flexible link preset
(config/rotary_flexible_link/: a Quanser SRV02 servo with the flexible link and its strain
gauge). The motor's numbers are the SRV02 User Manual's (Table 3.1); the link's are Quanser's
setup scripts' (config_flexgage_exp.m): both cited in config/rotary_flexible_link/fo_smc.yaml."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from flexlink_control.cli import main as cli_main
from flexlink_control.core.assembly import build_design
from flexlink_control.core.errors import ConfigError
from flexlink_control.core.laws.excitation import Excitation, ExcitationConfig
from flexlink_control.core.model import PhysicalParams, compute_modes, state_space
from flexlink_control.core.model.actuator import Actuator
from flexlink_control.core.parameters.config import ControllerConfig, PlantConfig
from flexlink_control.core.params import load_params_file
from flexlink_control.core.planning import load_plan
from flexlink_control.core.resources import config_path
from flexlink_control.sim.loader import Setup, controller_params, plant_params
from flexlink_control.sim.plant import Plant
from flexlink_control.sim.simulate import (
    metrics,
    run_closed_loop,
    run_closed_loop_fast,
)
from flexlink_control.tools.identify import IdentificationError, identify, record_excitation

RIG = "rotary_flexible_link/"
#: SRV02 User Manual v1.0, Table 3.1 (high gear).
SRV02 = dict(R_m=2.6, k_t=7.68e-3, k_m=7.68e-3, K_g=70.0, eta_m=0.69, eta_g=0.90, B_eq=0.015)


def _motor(**over) -> Actuator:
    s = SRV02
    kw = dict(
        kind="dc_motor",
        resistance=s["R_m"],
        torque_constant=s["k_t"],
        back_emf_constant=s["k_m"],
        gear_ratio=s["K_g"],
        motor_efficiency=s["eta_m"],
        gear_efficiency=s["eta_g"],
    )
    kw.update(over)
    return Actuator(**kw)


def _rig_files():
    return config_path(RIG + "fo_smc.yaml"), config_path(RIG + "plant_sim.yaml")


def test_srv02_volt_to_torque_gain_and_back_emf_damping():
    """tau = eta_g eta_m K_g k_t (V - K_g k_m w) / R_m: about 0.13 N m per volt at the load and
    about 0.07 N m s/rad of back-EMF damping (the issue's figures from the manual's values)."""
    s, a = SRV02, _motor()
    b = s["eta_g"] * s["eta_m"] * s["K_g"] * s["k_t"] / s["R_m"]
    assert a.gain == pytest.approx(b, rel=1e-12)
    assert a.gain == pytest.approx(0.1284, abs=1e-4)
    assert a.damping == pytest.approx(b * s["K_g"] * s["k_m"], rel=1e-12)
    assert a.damping == pytest.approx(0.0690, abs=1e-4)
    assert replace(a, viscous=s["B_eq"]).damping == pytest.approx(a.damping + s["B_eq"])
    # the preset carries exactly these values
    cfg = ControllerConfig.coerce(controller_params(_rig_files()[0]))
    assert cfg.model.actuator == replace(a, viscous=s["B_eq"])
    assert cfg.model.actuator.unit == "V"


def test_motor_model_is_the_torque_model_driven_through_the_motor():
    """state_space with a DC motor: B scaled by the gain, the damping fed back on the hub rate
    (x' = A x + B_tau (b V - d theta_c')), built here from the torque model."""
    md = compute_modes(PhysicalParams(rho=0.17, length=0.381, EI=0.103, J0=2.08e-3, zeta=0.03), 3)
    a = _motor(viscous=0.015)
    t = state_space(md)
    m = state_space(replace(md, actuator=a))
    cv = np.zeros(t.A.shape[0])
    cv[4:] = t.C[0, :4]  # theta_c' = theta' + sum phi_i'(0) p_i'
    np.testing.assert_allclose(m.A, t.A - a.damping * np.outer(t.B[:, 0], cv), atol=1e-12)
    np.testing.assert_allclose(m.B, a.gain * t.B, atol=1e-15)
    np.testing.assert_array_equal(m.C, t.C)
    # a unit torque is still a unit torque: added hub damping is N m s/rad, not per volt
    np.testing.assert_allclose(
        m.with_hub_damping(0.5).A, state_space(replace(md, actuator=replace(a, viscous=0.515))).A
    )
    assert replace(md, actuator=a).J_command == pytest.approx(md.J / a.gain)


def test_constant_voltage_runs_at_the_no_load_speed():
    """At a constant voltage the hub settles at b V / d: V / (K_g k_m) without B_eq (the motor's
    no-load speed at the load), b V / (d + B_eq) with it: the plant's physics in volts."""
    md = compute_modes(PhysicalParams(rho=0.17, length=0.381, EI=0.103, J0=2.08e-3, zeta=0.03), 3)
    for viscous in (0.0, SRV02["B_eq"]):
        a = _motor(viscous=viscous)
        p = Plant(replace(md, actuator=a), 1e-3, [0.0], u_max=10.0)
        for _ in range(3000):
            p.step(2.0)
        want = a.gain * 2.0 / a.damping
        assert p.hub_velocity == pytest.approx(want, rel=1e-4)
    assert 2.0 / (SRV02["K_g"] * SRV02["k_m"]) == pytest.approx(3.720, abs=1e-3)


def test_disturbance_and_friction_are_torques_on_a_motor_arm():
    """plant_sim's disturbance stays a torque [N m]: with 0 V the hub drifts at d0 / damping."""
    md = compute_modes(PhysicalParams(rho=0.17, length=0.381, EI=0.103, J0=2.08e-3, zeta=0.03), 3)
    a = _motor()
    p = Plant(replace(md, actuator=a), 1e-3, [0.0], u_max=10.0, disturbance=0.02)
    for _ in range(3000):
        p.step(0.0)
    assert p.hub_velocity == pytest.approx(0.02 / a.damping, rel=1e-4)


def test_current_limit_clips_the_voltage():
    """With an amplifier limit of 1 A at rest, 10 V is cut to i R = 2.6 V; at the hub rate w the
    window moves with the back-EMF, K_g k_m w +- i R."""
    md = compute_modes(PhysicalParams(rho=0.17, length=0.381, EI=0.103, J0=2.08e-3, zeta=0.03), 3)
    a = _motor(current_limit=1.0)
    p = Plant(replace(md, actuator=a), 1e-3, [0.0], u_max=10.0)
    assert p.saturate(10.0) == pytest.approx(2.6)
    assert p.saturate(-10.0) == pytest.approx(-2.6)
    assert p.saturate(1.0) == 1.0
    for _ in range(200):
        u = p.step(10.0)
        assert abs(a.current(u, p.hub_velocity)) <= 1.0 + 0.05  # checked at each period's start
    w = p.hub_velocity
    assert w > 1.0
    assert p.saturate(10.0) == pytest.approx(min(10.0, a.back_emf * w + 2.6), rel=1e-9)
    # the fused loop hands a current-limited plant to the object loop: the same run
    over = {"actuator.current_limit": 1.0}
    s1, s2 = (Setup.from_files(*_rig_files(), plant_overrides=over) for _ in range(2))
    tr1 = run_closed_loop(s1.controller, s1.plant, s1.reference, 0.5)
    tr2 = run_closed_loop_fast(s2.controller, s2.plant, s2.reference, 0.5)
    np.testing.assert_array_equal(tr1.u, tr2.u)
    assert np.abs(tr1.u).max() < 10.0  # the limit does cut in


def test_fused_loop_matches_the_object_loop_on_the_rig():
    """Volts, back-EMF, the encoder's resolution and the strain gauge's noise: the fused loop is
    the object loop to rounding."""
    s1, s2 = (Setup.from_files(*_rig_files()) for _ in range(2))
    a = run_closed_loop(s1.controller, s1.plant, s1.reference, 1.0)
    b = run_closed_loop_fast(s2.controller, s2.plant, s2.reference, 1.0)
    # to rounding: 1e-9 rad, and 1e-9 of the 10 V range (on an AMD EPYC machine the two differed
    # by 1.8e-9 V at sample 947; the machine of an earlier CI run passed 1e-9 V)
    for k, tol in (("tip_true", 1e-9), ("theta_t", 1e-9), ("theta_c", 1e-9), ("u", 1e-8)):
        np.testing.assert_allclose(getattr(b, k), getattr(a, k), rtol=0, atol=tol, err_msg=k)


def test_link_stiffness_conversion_gives_quanser_3_hz():
    """Quanser's lumped stiffness K = (2 pi 3 Hz)^2 J_link is the link's oscillation with the
    servo held; the preset's EI gives the same 3 Hz as the clamped-free beam's first mode
    (hub inertia 1e6 kg m^2 for a held servo), and 4.65 Hz with the servo free."""
    pp = PlantConfig.coerce(plant_params(_rig_files()[1])).model
    held = compute_modes(replace(pp.physical, J0=1e6), 1)
    assert held.omega[0] / (2 * math.pi) == pytest.approx(3.0, abs=1e-3)
    free = pp.modal(1)
    assert free.omega[0] / (2 * math.pi) == pytest.approx(4.65, abs=0.01)
    assert pp.rho * pp.length == pytest.approx(0.065)  # 65 g
    assert pp.length == pytest.approx(15 * 0.0254)  # 15 in
    # J_eq of the SRV02 in high gear (Quanser's formula with the manual's values)
    J = [
        m * r**2 / 2 for m, r in ((0.005, 6.35e-3), (0.030, 0.019), (0.030, 0.019), (0.083, 0.032))
    ]
    assert pp.J0 == pytest.approx(sum(J) + 70**2 * (3.90e-7 + 7.06e-8) * 0.90, rel=1e-9)


def _bound(cfg: ControllerConfig, move: float) -> float:
    """2 T_rigid + 2 T_1 of the arm: T_rigid = 2 sqrt(move J / (b u_max)) (without the
    back-EMF, which only slows the rigid move: the stricter bound), T_1 = 2 pi / omega_1."""
    md = cfg.model.modal(1)
    return 4.0 * math.sqrt(move * md.J_command / cfg.control.u_max) + 4.0 * math.pi / md.omega[0]


def test_rig_preset_design_passes_every_check():
    c, _ = _rig_files()
    d = build_design(controller_params(c))
    assert d.rho_truth < 1.0 and d.rho_delay < 1.0 and d.friction_scan.stable
    assert cli_main(["design", str(c)]) == 0


@pytest.mark.parametrize("scenario", ["regulation", "planned"])
def test_rig_moves_45_degrees_within_the_bound(scenario, tmp_path):
    """Target (issue 24): on the rig's model with all its modes, the encoder's 4096 counts/rev
    and 0.1 mrad of strain-gauge noise, a 45-degree move within 1 mrad of the tip no later than
    2 T_rigid + 2 T_1, within +-10 V."""
    c, p = _rig_files()
    over = {}
    if scenario == "planned":
        plan = tmp_path / "plan.json"
        args = ["plan", str(c), "--plant", str(p), "--out", str(plan), "--quiet", "--no-figures"]
        assert cli_main(args) == 0
        over = {"reference.plan_file": str(plan)}
    s = Setup.from_files(c, p, scenario=scenario, controller_overrides=over)
    assert s.plant.quantization[0] == pytest.approx(2 * math.pi / 4096)
    assert s.plant.noise_std[1] == pytest.approx(1e-4)
    tr = s.run(3.0, fast=True)
    m = metrics(tr)
    bound = _bound(s.config, math.pi / 4)
    assert 0.6 < bound < 0.7
    assert m["settling_time_1mrad"] <= bound, (m, bound)
    assert np.abs(tr.u).max() <= 10.0


def test_rig_rejects_a_constant_disturbance():
    """Target (issue 24): a constant 0.05 N m on the hub (0.39 V) is rejected: the tip settles
    within 1 mrad of the target and stays (the observer estimates it, in volts)."""
    c, p = _rig_files()
    s = Setup.from_files(c, p, plant_overrides={"disturbance": 0.05})
    tr = s.run(4.0, fast=True)
    m = metrics(tr)
    assert math.isfinite(m["settling_time_1mrad"]), m
    late = tr.t > 3.0
    assert np.abs(tr.tip_true[late] - math.pi / 4).max() < 1e-3


def test_bad_motor_parameters_refused_in_one_line(tmp_path, capsys):
    c, _ = _rig_files()
    bad = tmp_path / "bad.yaml"
    bad.write_text(c.read_text().replace("resistance: 2.6", "resistance: 0.0"))
    assert cli_main(["design", str(bad)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "actuator.resistance" in err[0], err
    with pytest.raises(ConfigError, match="actuator.type"):
        Actuator(kind="stepper")
    with pytest.raises(ConfigError, match="gear_efficiency"):
        _motor(gear_efficiency=1.5)


def test_plan_file_keeps_the_motor(tmp_path):
    c, p = _rig_files()
    out = tmp_path / "plan.json"
    args = ["plan", str(c), "--plant", str(p), "--out", str(out), "--quiet", "--no-figures"]
    assert cli_main(args) == 0
    plan = load_plan(out)
    assert plan.start == 0.0
    assert plan.modal.actuator == ControllerConfig.coerce(controller_params(c)).model.actuator
    assert plan.u_max == 10.0


@pytest.fixture(scope="module")
def rig_recording():
    """20 s of the rig's excitation (config/rotary_flexible_link/excite.yaml's numbers) on its
    plant_sim model: the encoder's steps, the gauge's noise, volts in."""
    pc = PlantConfig.coerce(plant_params(_rig_files()[1]))
    plant = Plant.from_config(pc)
    ex = load_params_file(config_path(RIG + "excite.yaml"), "excite")
    cfg = ExcitationConfig(
        kp=ex["excite.kp"],
        kd=ex["excite.kd"],
        f_high=ex["excite.f_high"],
        amplitude=ex["excite.amplitude"],
        u_max=ex["control.u_max"],
        duration=20.0,
        hold_before=0.0,
        hold_after=0.0,
    )
    return record_excitation(Excitation(cfg, pc.dt), plant), pc.model.modal(5)


def test_identification_from_volts_recovers_gain_and_damping(rig_recording):
    """Target (issue 24): from a voltage excitation the volt-to-torque gain within 2 % and the
    damping (back-EMF and B_eq) within 10 %, given the arm's inertia; the modes as for a torque."""
    rec, truth = rig_recording
    idn = identify(rec, 2, truth.length, motor=True, inertia=truth.J)
    a = truth.actuator
    assert abs(idn.actuator.gain / a.gain - 1.0) < 0.02
    assert abs(idn.actuator.damping / a.damping - 1.0) < 0.10
    np.testing.assert_allclose(idn.omega, truth.omega[:2], rtol=0.005)
    np.testing.assert_allclose(idn.phi_prime_0, truth.phi_prime_0[:2], rtol=0.03)
    np.testing.assert_allclose(idn.phi_tip, truth.phi_tip[:2], rtol=0.03)
    mo = idn.extra["motor"]
    assert abs(mo["gain_N_m_per_V"] - a.gain) < 5 * mo["gain_stderr"] + 1e-3 * a.gain
    # the identified model is the arm's: the same response to volts as the truth's two modes
    ss_id = state_space(idn.modal())
    ss_tr = state_space(replace(truth.truncated(2), zeta=idn.zeta))
    for w in (2.0, 0.7 * truth.omega[0], 1.3 * truth.omega[0]):
        h = [
            (s.C @ np.linalg.solve(1j * w * np.eye(s.A.shape[0]) - s.A, s.B))[:, 0]
            for s in (ss_id, ss_tr)
        ]
        np.testing.assert_allclose(h[0], h[1], rtol=0.03)
    # a torque model of the same data does not hold: the back-EMF is not a mode ...
    with pytest.raises(IdentificationError, match="modes"):
        identify(rec, 2, truth.length, friction=False)
    # ... unless the hub's viscous friction is fitted (the default): a motor driven by volts is
    # a torque source b u with the damping b kappa, so the per-volt model is the same arm
    tq = identify(rec, 2, truth.length)
    assert tq.J == pytest.approx(truth.J / a.gain, rel=0.02)
    visc = tq.extra["hub_friction"]["viscous_N_m_s_per_rad"]
    assert visc == pytest.approx(a.damping / a.gain, rel=0.1)


def test_identify_cli_with_volts_and_a_deflection_channel(rig_recording, tmp_path, capsys):
    """flexlink identify on a CSV whose tip column is the gauge's alpha, --actuator dc_motor
    --inertia J --tip-signal deflection: the fragment holds the equivalent motor, and --configs
    writes a rig that designs."""
    rec, truth = rig_recording
    csv_file = tmp_path / "rig.csv"
    alpha = rec.theta_t - rec.theta_c
    np.savetxt(
        csv_file,
        np.column_stack([rec.t, rec.u, rec.theta_c, alpha]),
        delimiter=",",
        header="t,u,theta_c,theta_t",
        comments="",
    )
    c, p = _rig_files()
    out, d = tmp_path / "model.yaml", tmp_path / "arm"
    args = ["identify", str(csv_file), "--modes", "2", "--length", str(truth.length)]
    args += ["--out", str(out), "--actuator", "dc_motor", "--inertia", str(truth.J)]
    args += ["--tip-signal", "deflection", "--configs", str(d), "--controller", str(c)]
    args += ["--plant", str(p), "--plots", str(tmp_path / "plots"), "--quiet"]
    assert cli_main(args) == 0
    assert (tmp_path / "plots" / "frf.png").exists()
    assert (tmp_path / "plots" / "residuals.png").exists()
    frag = load_params_file(out, "/**")
    assert frag["actuator.type"] == "dc_motor"
    gain = frag["actuator.torque_constant"] / frag["actuator.resistance"]
    assert gain == pytest.approx(truth.actuator.gain, rel=0.02)
    assert frag["model.J"] == pytest.approx(truth.J)
    assert "--actuator dc_motor" in out.read_text().splitlines()[0]
    cfg = ControllerConfig.coerce(controller_params(d / "fo_smc.yaml"))
    assert cfg.model.actuator.damping == pytest.approx(truth.actuator.damping, rel=0.1)
    # --inertia without a motor is refused in one line
    bad = ["identify", str(csv_file), "--modes", "2", "--length", "0.381", "--out", str(out)]
    assert cli_main(bad + ["--inertia", "0.005", "--quiet"]) == 2
    assert "--actuator dc_motor" in capsys.readouterr().err


def test_paper_arm_with_a_deflection_sensor_is_as_fast_as_with_the_tip_angle():
    """Target (issue 24): the paper's arm with the deflection output has a verified design (the
    same: theta_t = theta_c + alpha is an invertible transform of the outputs) and regulates no
    slower than 1.2 x the absolute-angle design, with the same 0.1 mrad of noise on each sensor
    (the reconstructed tip angle carries the hub's noise too)."""
    times = {}
    for sig in ("angle", "deflection"):
        s = Setup.from_files(
            controller_overrides={"joints.tip_signal": sig},
            plant_overrides={"tip_signal": sig, "noise_std": [1e-4, 1e-4], "seed": 2},
        )
        times[sig] = metrics(s.run(3.0, fast=True))["settling_time_1mrad"]
    assert math.isfinite(times["angle"])
    assert times["deflection"] <= 1.2 * times["angle"], times
