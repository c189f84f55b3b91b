"""Minimum-time planned moves (flexlink plan) and the planned reference the law tracks."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from flexlink_control.cli import main
from flexlink_control.core.errors import ConfigError
from flexlink_control.core.model import ModalData, state_space
from flexlink_control.core.parameters.config import ControllerConfig
from flexlink_control.core.planning import Plan, PlanError, load_plan, plan_move
from flexlink_control.core.resources import config_path
from flexlink_control.sim.loader import Setup, controller_params
from flexlink_control.sim.simulate import metrics, run_closed_loop, run_closed_loop_fast

MOVE = (math.pi / 8, math.pi / 4)  # the paper's move (X(0) and theta_d)
ARMS = [
    ("fo_smc.yaml", "plant_sim.yaml"),  # Table 1
    ("physical/fo_smc.yaml", "physical/plant_sim.yaml"),
]


def _truth(ctrl_file):
    cfg = ControllerConfig.coerce(controller_params(config_path(ctrl_file)))
    return cfg, cfg.model.modal(max(cfg.design_modes, cfg.verify.truth_modes))


@pytest.fixture(scope="module")
def plans(tmp_path_factory):
    """The shipped default plan (margin 0.2) of each arm, as files."""
    d = tmp_path_factory.mktemp("plans")
    out = {}
    for ctrl, _ in ARMS:
        cfg, md = _truth(ctrl)
        p = plan_move(md, cfg.dt, *MOVE, cfg.control.u_max, margin=0.2)
        f = d / (ctrl.replace("/", "_") + ".json")
        p.save(f)
        out[ctrl] = (p, f)
    return out


@pytest.mark.parametrize("ctrl", [a[0] for a in ARMS])
def test_minimum_time_of_the_flexible_link(ctrl):
    """Issue 23's LP measurement: the 5-mode truth's rest-to-rest minimum time is 0.748 s on
    both arms; the rigid bang-bang bound 2 sqrt(move J / u_max) (textbook: Kirk, Optimal Control
    Theory, 5.4) is 0.728 s; the move ends at rest."""
    cfg, md = _truth(ctrl)
    p = plan_move(md, cfg.dt, *MOVE, cfg.control.u_max)
    assert md.nmodes == 5
    assert p.horizon == pytest.approx(0.748, abs=1e-9)
    assert p.rigid_bound == pytest.approx(2 * math.sqrt(math.pi / 8 * md.J / 0.5), rel=1e-12)
    assert p.rigid_bound == pytest.approx(0.728, abs=5e-4)
    assert np.abs(p.u).max() <= 0.5 + 1e-12
    assert p.residual["end_state_error"] < 1e-9
    # one period less is infeasible: the horizon is the minimum
    with pytest.raises(PlanError):
        plan_move(md, cfg.dt, *MOVE, cfg.control.u_max, max_horizon=0.747)


def test_a_nearly_rigid_link_moves_in_the_bang_bang_time():
    """With one very stiff mode the flexible minimum time tends to the rigid bang-bang time."""
    md = ModalData(
        omega=np.array([3000.0]),
        phi_prime_0=np.array([0.1]),
        phi_tip=np.array([0.01]),
        J=0.2,
        length=1.0,
        zeta=0.0,
    )
    p = plan_move(md, 1e-3, 0.0, 0.5, 1.0)
    assert p.rigid_bound == pytest.approx(2 * math.sqrt(0.5 * 0.2 / 1.0))
    assert p.rigid_bound <= p.horizon <= p.rigid_bound + 0.005
    # bang-bang: (nearly) full torque forward, then full torque back, one switch
    assert np.mean(np.abs(p.u) > 0.99) > 0.95
    assert np.count_nonzero(np.diff(np.sign(p.u[np.abs(p.u) > 1e-9]))) == 1


def test_the_rigid_time_from_a_moving_start_is_the_bang_bang_one():
    """The double integrator's minimum time to rest at the target (a textbook result): from rest
    2 sqrt(d J / U); moving towards the target with v^2 / (2 a) = d, the brake alone, |v| / a;
    moving away, the stop and then the rest-to-rest move over the longer distance. And the
    branch's remainder of a nearly rigid link takes that time to within a few periods, from the
    moving state its prefix leaves (the bound the remainder's search starts from)."""
    from flexlink_control.core.planning.adaptive import branch_plan
    from flexlink_control.core.planning.lp import rigid_time

    J, U, d = 0.2, 1.0, 0.5
    a = U / J
    assert rigid_time(J, 0.0, 0.0, d, U) == pytest.approx(2 * math.sqrt(d * J / U))
    v = math.sqrt(2 * a * d)
    assert rigid_time(J, 0.0, v, d, U) == pytest.approx(v / a)
    assert rigid_time(J, 0.0, -1.0, d, U) == pytest.approx(
        1 / a + 2 * math.sqrt((d + 1 / (2 * a)) / a)
    )
    assert rigid_time(J, d, 0.0, 0.0, U) == pytest.approx(2 * math.sqrt(d * J / U))  # mirrored
    md = ModalData(
        omega=np.array([3000.0]),
        phi_prime_0=np.array([0.1]),
        phi_tip=np.array([0.01]),
        J=J,
        length=1.0,
        zeta=0.0,
    )
    p = plan_move(md, 1e-3, 0.0, d, U)
    b = branch_plan(p, 1.0, 300)  # the remainder from 0.3 s, accelerating
    x = p.x[300]
    rest = rigid_time(J, x[0], x[2], d, p.u_limit)
    assert rest <= b.horizon - 0.3 + 1e-9 <= rest + 0.005


def test_plan_is_a_trajectory_of_its_model_and_keeps_its_limits():
    cfg, md = _truth("fo_smc.yaml")
    rate = 0.02  # N m per period
    p = plan_move(md, cfg.dt, *MOVE, 0.5, margin=0.1, rate_limit=rate)
    ss = state_space(md)
    Ad, Bd = ss.discretize(cfg.dt)
    x = p.x[0].copy()
    for k, uk in enumerate(p.u):
        x = Ad @ x + Bd[:, 0] * uk
        np.testing.assert_allclose(x, p.x[k + 1], rtol=0, atol=1e-12)
    assert np.abs(p.u).max() <= 0.45 + 1e-12
    du = np.diff(np.concatenate([[0.0], p.u, [0.0]]))  # from rest and back to rest
    assert np.abs(du).max() <= rate + 1e-7
    assert p.residual["end_state_error"] < 1e-9
    free = plan_move(md, cfg.dt, *MOVE, 0.5, margin=0.1)
    assert p.horizon > free.horizon  # the rate limit costs time
    assert p.tip()[-1] == pytest.approx(math.pi / 4, abs=1e-9)


def test_margin_costs_what_the_torque_bound_says():
    cfg, md = _truth("fo_smc.yaml")
    a = plan_move(md, cfg.dt, *MOVE, 0.5)
    b = plan_move(md, cfg.dt, *MOVE, 0.5, margin=0.2)
    assert b.rigid_bound / a.rigid_bound == pytest.approx(1 / math.sqrt(0.8), rel=1e-12)
    assert a.horizon < b.horizon
    assert np.abs(b.u).max() <= 0.4 + 1e-12


def test_robust_plan_ends_within_tolerance_on_the_scaled_truths():
    cfg, md = _truth("physical/fo_smc.yaml")
    tol = 1e-4
    nominal = plan_move(md, cfg.dt, *MOVE, 0.5, margin=0.2)
    robust = plan_move(md, cfg.dt, *MOVE, 0.5, margin=0.2, robust_scales=(0.9, 1.1))
    from flexlink_control.core.planning import residual_vibration

    off = residual_vibration(nominal, scales=(0.9, 1.1))
    for s in ("x0.9", "x1.1"):
        assert robust.residual[f"tip_vibration_{s}"] <= tol * (1 + 1e-6)
        assert off[f"tip_vibration_{s}"] > 10 * tol  # the constraint is what holds it
    assert robust.residual["end_state_error"] < 1e-9  # still at rest on the nominal model
    assert robust.horizon > nominal.horizon


def test_payload_robust_plan_ends_within_tolerance_with_the_payloads(tmp_path, capsys):
    """flexlink plan --robust-payload: the physical link's modes with each tip mass are truths
    the move ends at rest on (the tip's vibration within the tolerance; the nominal plan leaves
    ten times more); the file keeps their labels; a table model, a negative mass and a word are
    refused with exit 2."""
    from flexlink_control.core.planning import residual_vibration

    params = controller_params(config_path("physical/fo_smc.yaml"))
    cfg, md = _truth("physical/fo_smc.yaml")
    heavy = ControllerConfig.coerce(dict(params, **{"model.m_p": 0.05})).model.modal(5)
    assert heavy.J_command > 1.25 * md.J_command  # m_p l^2 = 0.05 on J = 0.169 kg m^2
    nominal = plan_move(md, cfg.dt, *MOVE, 0.5, margin=0.2)
    assert residual_vibration(nominal, truths={"m": heavy})["tip_vibration_m"] > 1e-3
    out = tmp_path / "p.json"
    args = ["plan", str(config_path("physical/fo_smc.yaml")), "--out", str(out), "--no-figures"]
    assert main([*args, "--robust-payload", "0.025,0.05", "--quiet"]) == 0
    assert "residual tip vibration with the payloads: m_p=0.025kg" in capsys.readouterr().out
    p = load_plan(out)
    assert p.robust_truths == ("m_p=0.025kg", "m_p=0.05kg") and p.vibration_tol == 1e-4
    for k in p.robust_truths:
        assert p.residual[f"tip_vibration_{k}"] <= 1e-4 * (1 + 1e-6)
    assert p.residual["end_state_error"] < 1e-9 and p.horizon > nominal.horizon
    # the vibration recomputed from the file's torques on the heavy truth
    again = residual_vibration(p, truths={"m": heavy})["tip_vibration_m"]
    assert again == pytest.approx(p.residual["tip_vibration_m_p=0.05kg"], rel=1e-9)
    for bad, msg in (
        (["--robust-payload", "-1"], "masses must be >= 0 kg"),
        (["--robust-payload", "heavy"], "comma-separated masses"),
    ):
        assert main([*args, *bad]) == 2
        assert msg in capsys.readouterr().err
    table = ["plan", "--out", str(out), "--robust-payload", "0.05"]
    assert main(table) == 2
    assert "needs model.source physics" in capsys.readouterr().err


def test_plan_file_round_trip_and_bad_files(tmp_path, plans):
    p, f = plans["fo_smc.yaml"]
    q = load_plan(f)
    np.testing.assert_array_equal(q.u, p.u)
    np.testing.assert_array_equal(q.x, p.x)
    assert q.horizon == p.horizon and q.margin == 0.2 and q.modes == 5
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps({"format": "something else"}))
    with pytest.raises(ConfigError, match="not a plan file"):
        load_plan(bad)
    bad.write_text("{")
    with pytest.raises(ConfigError, match="not JSON"):
        load_plan(bad)
    d = p.to_dict()
    d["x"] = d["x"][:-1]
    bad.write_text(json.dumps(d))
    with pytest.raises(ConfigError, match="do not fit"):
        Plan.from_dict(json.loads(bad.read_text()))
    with pytest.raises(ConfigError, match="cannot read"):
        load_plan(tmp_path / "missing.json")


def _planned(ctrl, plant, f, **plant_over):
    return Setup.from_files(
        config_path(ctrl),
        config_path(plant),
        scenario="planned",
        controller_overrides={"reference.plan_file": str(f)},
        plant_overrides=plant_over,
    )


@pytest.mark.parametrize("ctrl, plant", ARMS)
def test_the_law_tracks_the_plan_exactly_from_rest(ctrl, plant, plans):
    """From rest on a truth equal to the plan's model the reference is a trajectory of the
    plant: the law's feedforward (Gamma x_d' with the planned torque) and the offsets of the
    modes beyond the design model keep the tip on the plan to 0.1 urad (measured). Without the
    offsets the tip leaves the plan by 2.0 / 8.0 mrad (Table 1 / physical), without the planned
    torque in Gamma x_d' by 2.8 / 18.7 mrad."""
    p, f = plans[ctrl]
    x0 = [MOVE[0]] + [0.0] * 11
    s = _planned(ctrl, plant, f, initial_state=x0, **{"model.zeta": _truth(ctrl)[1].zeta})
    tr = s.run(1.2)
    n = p.u.size
    np.testing.assert_allclose(tr.u[:n], p.u, rtol=0, atol=2e-3)
    err = tr.tip_true - tr.theta_d
    assert np.abs(err).max() < 1e-6, np.abs(err).max()


@pytest.mark.parametrize("ctrl, plant", ARMS)
def test_planned_move_settles_within_target(ctrl, plant, plans):
    """Issue 23's target: the paper's move (from its X(0), with the initial deflection) within
    1 mrad of pi/4 by 0.85 s on the 5-mode truth (regulation today: 1.107 / 1.088 s)."""
    _, f = plans[ctrl]
    m = metrics(_planned(ctrl, plant, f).run(3.0))
    assert m["settling_time_target_1mrad"] <= 0.85, m
    assert abs(m["final_tip_error_rad"]) < 1e-4


def test_fused_loop_matches_the_object_loop_with_a_plan(plans):
    _, f = plans["physical/fo_smc.yaml"]
    runs = []
    for fast in (False, True):
        for over in ({}, {"friction.coulomb": 0.004, "delay": 0.5}):
            s = _planned("physical/fo_smc.yaml", "physical/plant_sim.yaml", f, **over)
            loop = run_closed_loop_fast if fast else run_closed_loop
            runs.append(loop(s.controller, s.plant, s.reference, 1.5))
    for a, b in ((runs[0], runs[2]), (runs[1], runs[3])):
        for k in ("theta", "theta_c", "theta_t", "tip_true", "sigma", "theta_d"):
            np.testing.assert_allclose(getattr(b, k), getattr(a, k), rtol=0, atol=1e-9)


def test_plan_for_another_model_or_rate_is_refused(plans):
    _, f = plans["fo_smc.yaml"]
    with pytest.raises(ConfigError, match="another model"):
        _planned("physical/fo_smc.yaml", "physical/plant_sim.yaml", f)
    with pytest.raises(ConfigError, match="Hz"):
        Setup.from_files(
            config_path("fo_smc.yaml"),
            config_path("plant_sim.yaml"),
            scenario="planned",
            controller_overrides={"reference.plan_file": str(f), "rate_hz": 500.0},
            plant_overrides={"rate_hz": 500.0},
        )
    with pytest.raises(ConfigError, match="plan_file"):
        Setup.from_files(scenario="planned")


def test_cli_plan_and_simulate(tmp_path, capsys):
    out = tmp_path / "plan.json"
    assert main(["plan", "--out", str(out), "--quiet"]) == 0
    text = capsys.readouterr().out
    assert "0.850 s" in text and "at full torque, nominal only: 0.748 s" in text
    assert out.with_suffix(".png").stat().st_size > 10_000
    assert (
        main(
            [
                "simulate",
                "--scenario",
                "planned",
                "--plan",
                str(out),
                "--out",
                str(tmp_path / "sim"),
                "--no-figures",
                "--quiet",
            ]
        )
        == 0
    )
    m = json.loads((tmp_path / "sim" / "metrics.json").read_text())
    assert m["settling_time_target_1mrad"] <= 0.85
    capsys.readouterr()
    assert main(["plan", "--out", str(out), "--robust", "0.9,x"]) == 2
    assert "--robust" in capsys.readouterr().err
    assert main(["plan", "--out", str(out), "--margin", "1.5"]) == 2
    # without --plan: the arm's move is planned into OUT/plan.json, as flexlink plan would
    assert (
        main(["simulate", "--scenario", "planned", "--out", str(tmp_path / "s2"), "--quiet"]) == 0
    )
    made = load_plan(tmp_path / "s2" / "plan.json")
    assert made.horizon == pytest.approx(0.850, abs=1e-9) and made.margin == 0.2
    m2 = json.loads((tmp_path / "s2" / "metrics.json").read_text())
    assert m2["settling_time_target_1mrad"] == m["settling_time_target_1mrad"]


def test_move_sequence_rests_then_moves_one_after_another(plans):
    p, _ = plans["fo_smc.yaml"]
    s = Setup.from_files(
        config_path("fo_smc.yaml"),
        config_path("plant_sim.yaml"),
        scenario="planned",
        controller_overrides={"reference.plan_file": str(plans["fo_smc.yaml"][1])},
    )
    from flexlink_control.core.planning import MoveSequence

    seq = MoveSequence(s.design, MOVE[0])
    g = s.design.surface.Gamma[0][0]
    assert seq.full(5.0) == (MOVE[0], g * MOVE[0], 0.0, 0.0, 0.0)  # rest before any move
    with pytest.raises(ConfigError, match="starts at"):
        seq.add(1.0, plan_move(_truth("fo_smc.yaml")[1], 1e-3, 0.0, 0.5, 0.5, margin=0.2))
    seq.add(1.0, p)
    assert seq.full(1.0 + 0.3) == s.reference.full(0.3)  # the move, from its start
    assert seq.full(0.999)[0] == MOVE[0]
    assert seq.end_time == pytest.approx(1.0 + p.horizon)
    assert seq.target == MOVE[1] and seq.full(50.0)[0] == pytest.approx(MOVE[1], abs=1e-12)
    back = plan_move(_truth("fo_smc.yaml")[1], 1e-3, MOVE[1], MOVE[0], 0.5, margin=0.2)
    with pytest.raises(ConfigError, match="before the last one ends"):
        seq.add(1.5, back)
    seq.add(seq.end_time, back)
    lo, hi, v = seq.envelope()
    assert (lo, hi) == (pytest.approx(MOVE[0], abs=0.05), pytest.approx(MOVE[1], abs=0.05))
    assert v > 0.0
