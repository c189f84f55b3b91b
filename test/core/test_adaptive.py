"""Planned moves on an arm whose frequencies are off the design model (issue 35, item 2): the
frequency scale estimated from the move's first samples, the rest of the move planned for it."""

from __future__ import annotations

import numpy as np
import pytest

from flexlink_control.core.assembly import adaptive
from flexlink_control.core.assembly.adaptive import AdaptiveMove, scaled_config
from flexlink_control.core.errors import ConfigError
from flexlink_control.core.model import state_space
from flexlink_control.core.params import load_params_file
from flexlink_control.core.planning.adaptive import branch_plan, estimate_scale
from flexlink_control.core.resources import config_path
from flexlink_control.sim.loader import Setup
from flexlink_control.sim.simulate import run_closed_loop, settling_time
from flexlink_control.tools.compare.run import plan_params
from flexlink_control.tools.compare.scenarios import _omega_scaled

ARMS = {
    "table1": ("fo_smc_planned.yaml", "plant_sim.yaml"),
    "physical": ("physical/fo_smc_planned.yaml", "physical/plant_sim.yaml"),
}


def _arm(arm):
    c, p = ARMS[arm]
    c = load_params_file(config_path(c), "fo_smc")
    p = load_params_file(config_path(p), "plant_sim")
    c, plan = plan_params(c, p)
    return c, p, plan


@pytest.fixture(scope="module")
def physical():
    return _arm("physical")


def _move(c, p, plan, scale, law="adaptive"):
    p2 = dict(p)
    p2.update(_omega_scaled(p2, scale))
    setup = Setup.from_params(dict(c), p2, scenario="planned")
    ctl = AdaptiveMove(setup.config, plan) if law == "adaptive" else setup.controller
    setup.plant.reset()
    tr = run_closed_loop(ctl, setup.plant, setup.reference, 3.0)
    return settling_time(tr.t, tr.tip_true - plan.target, 1e-3), ctl


def test_the_scale_is_estimated_from_a_start_off_rest_and_a_load(physical):
    """The deflection of the model at x 0.93 (between the grid's scales), from a deflected and
    moving start, under a constant 0.01 N m load besides the torques: the scale within 0.002.
    """
    _, _, plan = physical
    m = plan.modal.with_frequency_scale(0.93)
    ss = state_space(m)
    Ad, Bd = ss.discretize(plan.dt)
    rng = np.random.default_rng(3)
    x = np.zeros(Ad.shape[0])
    x[0] = plan.start
    x[1:3] = [0.002, -0.001]  # the first two modal coordinates
    x[7] = 0.01  # a modal rate
    n = 200
    u = plan.u[:n]
    yc, yt = np.empty(n + 1), np.empty(n + 1)
    for k in range(n + 1):
        yc[k], yt[k] = ss.C @ x
        if k < n:
            x = Ad @ x + Bd[:, 0] * (u[k] + 0.01)
    est = estimate_scale(plan.modal, plan.dt, yc, yt, u)
    assert abs(est.scale - 0.93) < 0.002, est.scale
    assert not est.at_edge
    # at rest and no load the grid's own scale comes back within its refinement
    yc2 = yc + 1e-4 * rng.standard_normal(n + 1)
    assert abs(estimate_scale(plan.modal, plan.dt, yc2, yt, u).scale - 0.93) < 0.005
    with pytest.raises(ConfigError):
        estimate_scale(plan.modal, plan.dt, yc[:-1], yt, u)
    with pytest.raises(ConfigError):
        estimate_scale(plan.modal, plan.dt, yc, yt, u, grid=(1.0, 0.9, 0.8))


def test_the_branch_keeps_the_prefix_and_ends_at_rest_on_its_arm(physical):
    _, _, plan = physical
    b = branch_plan(plan, 0.9, 200)
    assert np.array_equal(branch_plan(plan, plan.modal.with_frequency_scale(0.9), 200).u, b.u)
    assert np.array_equal(b.u[:200], plan.u[:200])
    assert np.all(np.abs(b.u) <= plan.u_limit + 1e-12)
    rest = np.zeros(b.x.shape[1])
    rest[0] = plan.target
    assert np.max(np.abs(b.x[-1] - rest)) < 1e-6
    # the same torques leave the nominal model vibrating: the branch is for its arm
    nominal = state_space(plan.modal)
    Ad, Bd = nominal.discretize(plan.dt)
    x = plan.x[0].copy()
    for uk in b.u:
        x = Ad @ x + Bd[:, 0] * uk
    assert np.max(np.abs(x - rest)) > 1e-4
    with pytest.raises(ConfigError):
        branch_plan(plan, 0.9, plan.u.size + 1)


@pytest.mark.parametrize("arm", ["table1", "physical"])
@pytest.mark.parametrize("scale", [0.9, 1.1])
def test_a_move_on_an_arm_10_percent_off_settles_within_a_second(arm, scale):
    """Issue 35's target: a planned move on omega x 0.9 and x 1.1 within 1 mrad in <= 1.0 s on
    both arms (FO-SMC on the plan as made: 1.323 / 1.217 s Table 1, 1.338 / 1.016 s physical,
    docs/design.md)."""
    c, p, plan = _arm(arm)
    ts, law = _move(c, p, plan, scale)
    assert law.fallback is None
    assert abs(law.scale - scale) < 0.005
    assert ts <= 1.0, ts
    shipped, _ = _move(c, p, plan, scale, law="shipped")
    assert shipped > 1.0  # what the re-planning is for


def test_the_nominal_arm_keeps_its_time(physical):
    c, p, plan = physical
    ts, law = _move(c, p, plan, 1.0)
    shipped, _ = _move(c, p, plan, 1.0, law="shipped")
    assert abs(law.scale - 1.0) < 0.002
    assert abs(ts - shipped) < 0.01, (ts, shipped)


def test_the_observer_moves_with_the_frequencies_where_as_given_it_fails(monkeypatch):
    """Table 1 at x 0.85: the shipped N on the scaled model fails the truth check (spillover);
    N times the scale passes every check the config requires, and the move is re-planned."""
    c, p, plan = _arm("table1")
    ts, law = _move(c, p, plan, 0.85)
    assert law.fallback is None and law.observer_exponent == 1.0
    assert ts <= 1.0, ts
    # with N as given only, the move goes on as planned with the design as given, and says why
    monkeypatch.setattr(adaptive, "OBSERVER_EXPONENTS", (0.0,))
    ts, law = _move(c, p, plan, 0.85)
    assert law.fallback and "unstable" in law.fallback
    shipped, _ = _move(c, p, plan, 0.85, law="shipped")
    assert abs(ts - shipped) < 0.05, (ts, shipped)


def test_scaled_config_scales_the_frequencies(physical):
    c, _, _ = physical
    from flexlink_control.core.parameters.config import ControllerConfig

    cfg = ControllerConfig.coerce(dict(c))
    s = scaled_config(cfg, 1.1)
    w0 = cfg.model.modal(3).omega
    w1 = s.model.modal(3).omega
    assert np.allclose(w1, 1.1 * w0, rtol=1e-9)
    assert s.observer.N == cfg.observer.N
    n15 = scaled_config(cfg, 1.1, 1.5).observer.N
    assert np.allclose(n15, np.asarray(cfg.observer.N) * 1.1**1.5)
    with pytest.raises(ConfigError):
        scaled_config(cfg, 0.0)


def test_an_unknown_payload_is_fitted_as_a_tip_mass(physical):
    """The physical link with the 0.05 kg tip mass the design does not know (the compare
    scenario ``payload``): a tip mass fits better than any frequency scale, within 5 g, and the
    move settles before the best baseline that measures what a real loop measures (the
    ZVD-shaped PD, 3.202 s in docs/comparison.md; FO-SMC on the plan as made 3.555 s)."""
    from flexlink_control.tools.compare.scenarios import _payload

    c, p, plan = physical
    p2 = dict(p)
    p2.update(_payload(p2, 0.05))
    setup = Setup.from_params(dict(c), p2, scenario="planned")
    law = AdaptiveMove(setup.config, plan)
    setup.plant.reset()
    tr = run_closed_loop(law, setup.plant, setup.reference, 4.0)
    assert law.payload is not None and abs(law.payload - 0.05) < 0.005, law.arm
    assert law.fit_costs["payload"] < law.fit_costs["scale"]
    assert settling_time(tr.t, tr.tip_true - plan.target, 1e-3) < 3.202


def test_the_damping_is_fitted_too():
    """Table 1 with the modes' damping 0.02 (the design's 0.05): the scale alone comes out 1 %
    off and its re-planned move is slower than the plan as made; with the damping fitted the
    scale is within 0.5 % and the move no slower than as planned."""
    c, p, plan = _arm("table1")
    p2 = dict(p, **{"model.zeta": 0.02})
    setup = Setup.from_params(dict(c), p2, scenario="planned")
    law = AdaptiveMove(setup.config, plan)
    setup.plant.reset()
    tr = run_closed_loop(law, setup.plant, setup.reference, 3.0)
    assert law.zeta is not None and law.zeta < 0.05
    assert abs(law.scale - 1.0) < 0.005
    ts = settling_time(tr.t, tr.tip_true - plan.target, 1e-3)
    setup.plant.reset()
    shipped = run_closed_loop(setup.controller, setup.plant, setup.reference, 3.0)
    assert ts <= settling_time(shipped.t, shipped.tip_true - plan.target, 1e-3) + 0.005


def test_a_move_shorter_than_the_identification_is_tracked_as_planned(physical):
    """A 1 mrad move is planned in less than the 0.2 s the fit needs: the law tracks the plan
    as made from its first step and says so."""
    import math

    c, p, _ = physical
    p2 = dict(p, **{"initial_state": [math.pi / 4 - 0.001]})
    c2, plan = plan_params(dict(c, **{"reference.plan_file": ""}), p2)
    assert plan.horizon < 0.2
    setup = Setup.from_params(dict(c2), p2, scenario="planned")
    law = AdaptiveMove(setup.config, plan)
    setup.plant.reset()
    tr = run_closed_loop(law, setup.plant, setup.reference, 1.0)
    assert law.fallback and "tracked as planned" in law.fallback
    assert law.scale is None
    assert settling_time(tr.t, tr.tip_true - plan.target, 1e-3) < 0.5
    with pytest.raises(ConfigError):
        AdaptiveMove(setup.config, plan, identify=0.0)
