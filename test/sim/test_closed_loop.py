"""The shipped configs in closed loop, offline: the acceptance numbers of issue 2.

The paper (section IV) claims convergence of theta_t to pi/4 (regulation) and to
exp(-t/2) sin t + 1 - exp(-t/2) (tracking) with |u| <= 0.5 N m; our targets:
|theta_t - theta_d| < 1 mrad from 1.2 s on (regulation) and 1.8 s on (tracking).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from flexlink_control.core.assembly import build_controller, build_design, build_reference
from flexlink_control.core.params import load_params_file
from flexlink_control.core.resources import config_path
from flexlink_control.sim.loader import Setup, build_plant
from flexlink_control.sim.simulate import metrics, run_closed_loop

#: The paper-only design (observer of F x, no disturbance estimate): this file checks the paper's
#: method in closed loop; the shipped default's own targets are in test_disturbance.py.
PAPER = config_path("fo_smc_paper.yaml")


def _cfg():
    return load_params_file(PAPER, "fo_smc"), load_params_file(
        config_path("plant_sim.yaml"), "plant_sim"
    )


def run(mode, duration, plant_over=None, ctrl_over=None):
    s = Setup.from_files(
        PAPER, scenario=mode, controller_overrides=ctrl_over, plant_overrides=plant_over
    )
    tr = s.run(duration)
    return tr, metrics(tr)


@pytest.mark.parametrize(
    "mode, limit, duration", [("regulation", 1.2, 4.0), ("tracking", 1.8, 6.0)]
)
def test_acceptance(mode, limit, duration):
    tr, m = run(mode, duration)
    assert m["finite"]
    assert m["settling_time_1mrad"] <= limit, m
    assert m["peak_command"] <= 0.5 + 1e-12
    assert abs(m["final_tip_error_rad"]) < 1e-4


def test_regulation_overshoot_below_ideal_full_state_smc():
    # The paper's surface overshoots under the +-0.5 N m saturation even with the true
    # state fed back (an ideal, unrealisable controller); the observer-based loop must
    # do no worse than that ideal.
    c, p = _cfg()
    d = build_design(c)
    plant = build_plant(p)
    S, F, GB = d.surface, d.F, d.GB
    idx = [0, 1, 2, 6, 7, 8]  # theta, p1, p2 and their rates in the 5-mode state
    peak = -np.inf
    for _ in range(4000):
        x = plant.x[idx]
        xd = np.zeros(6)
        xd[0] = math.pi / 4
        u = F[0] @ x - S.k2 / GB * np.sign(S.Gamma[0] @ (x - xd)) + S.k1 * (S.Gamma[0] @ xd) / GB
        peak = max(peak, float(plant.ss.C[1] @ plant.x) - math.pi / 4)
        plant.step(u)
    _, m = run("regulation", 4.0)
    assert 0.0 < m["max_overshoot_rad"] <= peak, (m["max_overshoot_rad"], peak)


def test_restart_at_rest_on_target_is_undisturbed():
    # What a watchdog re-initialisation looks like when the arm rests on the target:
    # the observer restarts from the least-deflection rest state and the arm does not move.
    c, p = _cfg()
    p["initial_state"] = [math.pi / 4]
    d = build_design(c)
    tr = run_closed_loop(build_controller(d, c), build_plant(p), build_reference(c), 2.0)
    assert np.max(np.abs(tr.tip_true - math.pi / 4)) < 1e-6


def test_observer_gets_applied_torque():
    # With saturation active the observer must integrate the clipped torque:
    # feeding it the raw torque instead diverges, so this could fail.
    c, p = _cfg()
    d = build_design(c)
    ctrl = build_controller(d, c)
    r = ctrl.step(math.pi / 8, math.pi / 8, math.pi / 4)
    assert abs(r.u) > 0.5 and abs(r.u_applied) == 0.5
    eta_expected = (
        d.observer.N @ (d.x0_map() @ np.array([math.pi / 8, math.pi / 8]))
        + d.observer.L @ np.array([math.pi / 8] * 2)
        + d.observer.H[:, 0] * r.u_applied
    )
    np.testing.assert_allclose(ctrl.eta, eta_expected, rtol=1e-12)


def test_robust_to_frequency_error_and_noise():
    # +-10 % natural frequencies in the plant, noise 1e-5 rad: still converges.

    for scale in (0.9, 1.1):
        c, p = _cfg()
        p["model.omega"] = [w * scale for w in p["model.omega"]]
        d = build_design(c)
        tr = run_closed_loop(build_controller(d, c), build_plant(p), build_reference(c), 8.0)
        m = metrics(tr)
        assert m["finite"] and m["settling_time_1mrad"] < 4.0, (scale, m)
    tr, m = run("regulation", 4.0, plant_over={"noise_std": [1e-5, 1e-5]})
    assert m["settling_time_1mrad"] < 1.5 and m["rms_tip_error_rad"] < 0.2


def test_boundary_layer_and_rate_limit_options():
    tr, m = run(
        "regulation", 4.0, ctrl_over={"control.boundary_layer": 0.01, "control.rate_limit": 0.1}
    )
    assert m["finite"] and m["settling_time_1mrad"] < 1.5
    assert np.max(np.abs(np.diff(tr.u))) <= 0.1 + 1e-12
    # A rate limit of 0.03 N m per sample is too slow for the shipped design (docs/design.md):
    # the loop does not settle; this documents the limit rather than hiding it.
    _, m = run("regulation", 4.0, ctrl_over={"control.rate_limit": 0.03})
    assert m["settling_time_1mrad"] == math.inf


class _Reference:
    """Straightforward numpy implementation of the paper's final law, for comparison."""

    def __init__(self, d, u_max):
        self.d, self.u_max = d, u_max
        self.eta = None

    def step(self, y, th, dth, ddth):
        o, S = self.d.observer, self.d.surface
        nx, nq = self.d.design_model.nstates, self.d.nq
        y = np.asarray(y)
        if self.eta is None:
            self.eta = self.d.x0_map() @ y
        g = o.G @ y + o.D @ self.eta
        xd = np.zeros(nx)
        xd[0], xd[nq] = th, dth
        dxd = np.zeros(nx)
        dxd[0], dxd[nq] = dth, ddth
        GB = self.d.GB
        sig = g[1] - S.Gamma[0] @ xd
        u = g[0] - S.k2 / GB * np.sign(sig) + (S.Gamma[0] @ dxd + S.k1 * S.Gamma[0] @ xd) / GB
        ua = float(np.clip(u, -self.u_max, self.u_max))
        self.eta = o.N @ self.eta + o.L @ y + o.H[:, 0] * ua
        return u, ua, sig


def test_step_matches_reference_implementation():
    c, p = _cfg()
    c["reference.mode"] = "tracking"
    d = build_design(c)
    ctrl = build_controller(d, c)
    ref = _Reference(d, 0.5)
    plant = build_plant(p)
    r_gen = build_reference(c)
    for k in range(3000):
        y = plant.measure()
        rd = r_gen(k * 1e-3)
        if ref.eta is not None:
            ref.eta = ctrl.eta.copy()  # same state: compare the law, not rounding drift
        a = ctrl.step(*y, *rd)
        u, ua, sig = ref.step(y, *rd)
        assert a.u == pytest.approx(u, rel=1e-9, abs=1e-10)  # u cancels terms of O(300)
        assert a.u_applied == pytest.approx(ua, rel=1e-9, abs=1e-10)
        assert a.sigma == pytest.approx(sig, rel=1e-9, abs=1e-10)
        plant.step(a.u_applied)


# --- Saturation: conditional stability (docs/design.md, "Saturation")
# ------------------------------
# The observer (N, L) shipped before 2026-12-14: stable at full loop gain (spectral radius 0.99169
# with
# the 5-mode truth) but unstable for loop gains 0.17..0.52, which a saturated actuator produces.
FORMER_N = [
    -72.33985540196736,
    0.0,
    0.0,
    0.0,
    0.0,
    -26.20038892084153,
    0.0,
    0.0,
    0.0,
    0.0,
    -12.667104806991203,
    0.0,
    0.0,
    0.0,
    0.0,
    -56.263145468187545,
]
FORMER_L = [
    0.17232683461173307,
    2.0947695993243003,
    -0.06304114270090996,
    6.908360146583016,
    0.06685690536449779,
    -2.3966310464662435,
    0.14359229375357885,
    3.173198351224006,
]


def _truth_scan(d, **plant_over):
    from flexlink_control.core.design import gain_reduction_scan

    _, p = _cfg()
    p.update(plant_over)
    plant = build_plant(p)
    A, B = plant.ss.discretize(plant.dt)
    return gain_reduction_scan(d.observer, A, B, plant.ss.C)


def test_full_state_smc_stable_for_every_loop_gain():
    # The reference point of the scan: the paper's surface with the true state fed back is not
    # conditionally stable, so any conditional stability comes from the observer.
    from flexlink_control.core.design import GAIN_GRID, spectral_radius

    c, p = _cfg()
    d = build_design(c)
    for over in ({}, {"model.zeta": 0.02}):
        pp = dict(p, **over)
        plant = build_plant(pp)
        A, B = plant.ss.discretize(plant.dt)
        K = np.zeros((1, A.shape[0]))
        K[0, [0, 1, 2, 6, 7, 8]] = d.F[0]
        assert max(spectral_radius(A + g * B @ K) for g in GAIN_GRID) < 1.0


def test_shipped_design_stable_for_every_loop_gain():
    c, _ = _cfg()
    d = build_design(c)
    assert not d.conditionally_stable and d.gain_scan.stable_down_to == pytest.approx(0.02)
    om = load_params_file(config_path("plant_sim.yaml"), "plant_sim")["model.omega"]
    for over in (
        {"model.omega": [w * 0.9 for w in om]},
        {"model.omega": [w * 1.1 for w in om]},
        {"model.zeta": 0.02},
    ):
        assert _truth_scan(d, **over).unstable_gains == (), over


def test_gain_scan_predicts_the_saturated_limit_cycle():
    # The former design: the scan flags it, and in closed loop with a lightly damped plant
    # (zeta 0.02, the model says 0.05) or a slow ramp it locks into a saturated ~20 Hz oscillation.
    # The shipped design, stable for every gain, settles in both.
    c, _ = _cfg()
    old = dict(c, **{"observer.N": FORMER_N, "observer.L": FORMER_L})
    d_old = build_design(old)
    assert d_old.conditionally_stable
    bad = d_old.gain_scan.unstable_gains
    assert 0.15 < min(bad) < 0.2 and 0.5 < max(bad) < 0.55, bad
    assert d_old.rho_truth < 1.0  # linearly stable: the failure is invisible to the usual check
    cases = [
        ("regulation", {"model.zeta": 0.02}, {}),
        ("ramp", {}, {"reference.initial": math.pi / 8, "reference.rate": 0.2}),
    ]
    for mode, plant_over, ref_over in cases:
        for ctrl, should_settle in ((old, False), (c, True)):
            cc = dict(ctrl, **{"reference.mode": mode}, **ref_over)
            _, p = _cfg()
            p.update(plant_over)
            tr = run_closed_loop(
                build_controller(build_design(cc), cc), build_plant(p), build_reference(cc), 8.0
            )
            late = tr.t >= 6.0
            saturated = np.mean(np.abs(tr.u[late]) >= 0.5 - 1e-9)
            err = np.max(np.abs(tr.tip_true[late] - tr.theta_d[late]))
            if should_settle:
                assert err < 1e-3 and saturated == 0.0, (mode, err, saturated)
            else:
                assert saturated > 0.8 and err > 5e-3, (mode, err, saturated)


def test_disturbance_offset_predicts_simulated_steady_state():
    # The linear steady-state analysis used by `flexlink tune --max-disturbance-offset` against the
    # simulated closed loop with a 0.01 N m constant disturbance torque (no integral action: an
    # offset stays).
    from flexlink_control.tools.tuning import disturbance_offset

    c, p = _cfg()
    d = build_design(c)
    plant = build_plant(p)
    A, B = plant.ss.discretize(plant.dt)
    predicted = 0.01 * disturbance_offset(d.observer, A, B, plant.ss.C)
    tr, _ = run("regulation", 8.0, plant_over={"disturbance": 0.01})
    simulated = float(np.mean(tr.tip_true[-500:] - tr.theta_d[-500:]))
    assert abs(predicted) > 1e-4
    assert simulated == pytest.approx(predicted, rel=0.02)


@pytest.mark.parametrize("delay", [0.5, 1.0])
def test_shipped_design_settles_with_an_input_delay(delay):
    # The plant applies each command `delay` periods late (the realtime loop's transport delay
    # is about half a period here): still within 1 mrad from 1.2 s (1.118 s without).
    tr, m = run("regulation", 4.0, plant_over={"delay": delay})
    assert m["settling_time_1mrad"] < 1.2 and abs(m["final_tip_error_rad"]) < 1e-4


def test_noise_gain_predicts_the_simulated_torque_noise():
    # The H2 norm of the linear loop from measurement noise to torque (python-control) against
    # the simulated torque std with 0.1 mrad white noise on both angles (linear: no saturation
    # at rest). Shipped design: predicted 0.0320 N m, simulated 0.0325 N m (seed 1).
    s = Setup.from_files(PAPER, plant_overrides={"noise_std": [1e-4, 1e-4], "seed": 1})
    predicted = s.design.noise.torque_std(1e-4)
    tr = s.run(8.0)
    simulated = float(np.std(tr.u[tr.t >= 6.0]))
    assert predicted == pytest.approx(simulated, rel=0.05)
    assert s.design.noise.tip > s.design.noise.hub  # the tip sensor is the noisy path
