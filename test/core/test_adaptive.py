"""Planned moves on an arm whose frequencies are off the design model (issue 35, item 2): the
frequency scale estimated from the move's first samples, the rest of the move planned for it."""

from __future__ import annotations

import numpy as np
import pytest

from flexlink_control.core.assembly import armfit
from flexlink_control.core.assembly.adaptive import SLOTS, AdaptiveMove, scaled_config
from flexlink_control.core.assembly.fitguards import fitted_guards
from flexlink_control.core.errors import ConfigError
from flexlink_control.core.model import state_space
from flexlink_control.core.params import load_params_file
from flexlink_control.core.planning.adaptive import branch_plan, fit_arm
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
    """The hub and tip of the model at x 0.93 (between the grid's scales), from a deflected and
    moving start, under a constant 0.01 N m load besides the torques: the scale within 0.002
    (the fit of both channels, :func:`fit_arm`, over the scales alone).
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

    def at(_mass):
        return plan.modal

    est = fit_arm(at, plan.dt, yc, yt, u)
    assert abs(est.scale - 0.93) < 0.002, est.scale
    assert not est.at_edge
    # with 0.1 mrad of noise on the hub: within the refinement of the grid
    yc2 = yc + 1e-4 * rng.standard_normal(n + 1)
    assert abs(fit_arm(at, plan.dt, yc2, yt, u).scale - 0.93) < 0.005
    with pytest.raises(ConfigError):
        fit_arm(at, plan.dt, yc[:-1], yt, u)
    with pytest.raises(ConfigError):
        fit_arm(at, plan.dt, yc, yt, u, scales=(1.0, 0.9, 0.8))


def test_the_continued_fit_finds_scale_damping_and_tip_mass_between_the_grid_points(physical):
    """The physical link at x 1.007 with a 0.0367 kg tip mass and damping 0.0671 (none of them
    on a grid point), 0.2 s of the plan's torques, 0.1 mrad of noise on both channels: the grid's
    best point, refined by a parabola along each axis, is off by more than its standard errors
    (the scale and the tip mass share a valley); continued to the residual's minimum
    (:func:`refine_arm`) every parameter is within four of its standard errors and the residual
    is the noise's.
    """
    import dataclasses

    from flexlink_control.core.parameters.config import ControllerConfig
    from flexlink_control.core.planning.adaptive import MASS_GRID, refine_arm

    c, _, plan = physical
    cfg = ControllerConfig.coerce(dict(c))

    def at(mass, zeta=cfg.model.zeta):
        mc = dataclasses.replace(cfg.model, m_p=cfg.model.m_p + mass, zeta=zeta)
        return mc.modal(plan.modes)

    truth = (1.007, 0.0671, 0.0367)
    ss = state_space(at(truth[2], truth[1]).with_frequency_scale(truth[0]))
    Ad, Bd = ss.discretize(plan.dt)
    rng = np.random.default_rng(5)
    x = np.zeros(Ad.shape[0])
    x[0] = plan.start
    n = 200
    u = plan.u[:n]
    y = np.empty((n + 1, 2))
    for k in range(n + 1):
        y[k] = ss.C @ x + 1e-4 * rng.standard_normal(2)
        if k < n:
            x = Ad @ x + Bd[:, 0] * u[k]
    grid = fit_arm(lambda m: at(m, truth[1]), plan.dt, y[:, 0], y[:, 1], u, masses=MASS_GRID)
    assert abs(grid.scale - truth[0]) > 3 * grid.scale_std or (
        abs(grid.mass - truth[2]) > 3 * grid.mass_std
    ), grid

    def model_of(p):
        return dataclasses.replace(at(p[2]), zeta=p[1]).with_frequency_scale(p[0])

    r = refine_arm(
        model_of,
        plan.dt,
        y[:, 0],
        y[:, 1],
        u,
        [grid.scale, 0.05, grid.mass],
        [0.8, 0.001, 0.0],
        [1.2, 0.3, 0.1],
        [0.01, 0.01, 0.005],
    )
    assert r.converged
    err = np.abs(r.params - truth)
    assert np.all(err < 4 * r.std), (r.params, r.std)
    assert np.all(r.std < [0.002, 0.003, 0.002]), r.std
    assert r.cost < 1.3 * 2 * n * 1e-8  # the noise: 2 n samples of (0.1 mrad)^2


def _drawn(scale, zeta, payload, below, duration=3.0):
    """A drawn arm of scripts/adaptive_moves.py (the physical link, 0.1 mrad of noise, from rest
    ``below`` rad under the target) run as fo_smc runs the re-planned move (0.3 s handover):
    (its law, its tip's settling [s], the duration of the minimum-time plan made knowing it)."""
    import math

    from flexlink_control.tools.compare.scenarios import _payload

    c = load_params_file(config_path(ARMS["physical"][0]), "fo_smc")
    p = load_params_file(config_path(ARMS["physical"][1]), "plant_sim")
    over = _omega_scaled(p, scale)
    if payload:
        over.update(_payload(dict(p, **over), payload))
    over.update({"model.zeta": zeta, "noise_std": [1e-4, 1e-4]})
    over["initial_state"] = [math.pi / 4 - below]
    p2 = dict(p, **over)
    c2, plan = plan_params(dict(c), p2)
    setup = Setup.from_params(
        dict(c2, **{"reference.replan": True, "reference.replan_handover": 0.3}),
        p2,
        scenario="planned",
    )
    tr = setup.run(duration)
    true = {k: v for k, v in p2.items() if k.startswith("model.") and k != "model.modes"}
    _, own = plan_params(dict(c, **true, **{"reference.plan_file": ""}), p2)
    return setup.controller, settling_time(tr.t, tr.tip_true - plan.target, 1e-3), own.horizon


def test_a_drawn_arm_between_the_grid_points_settles_within_its_own_plan():
    """A drawn arm of scripts/adaptive_moves.py (seed 0, mc18: x 1.007, damping 0.0671, a
    0.0367 kg tip mass, 0.627 rad below the target): the arm fitted to 0.2 % in scale, 1 g and
    0.003 in damping, and the move within 1.15x the minimum-time plan made knowing the arm (issue
    target). The grid's fit alone (x 0.994 with 0.0434 kg) took 2.134 s, 1.82x.
    """
    law, ts, own = _drawn(1.007, 0.0671, 0.0367, 0.6267)
    assert abs(law.scale - 1.007) < 0.002 and abs(law.payload - 0.0367) < 0.001, law.arm
    assert abs(law.zeta - 0.0671) < 0.003, law.arm
    assert ts <= 1.15 * own, (ts, own)


def test_the_plan_as_made_is_kept_where_it_settles_the_fitted_arm_sooner(monkeypatch):
    """A drawn arm (seed 7, mc24: x 1.0046, damping 0.0659, no tip mass, 0.291 rad below) that
    FO-SMC of the design as given tracks well: the job predicts, on the arm fitted, that the plan
    as made settles it before the remainder would, and keeps it; the prediction is the arm's
    settling within 5 ms, and the remainder switched in all the same settles later."""
    law, ts, _ = _drawn(1.0046, 0.0659, 0.0, 0.2906)
    assert law.phase == "as planned" and law.fallback and "kept" in law.fallback, law.fallback
    predicted = float(law.fallback.split("(")[1].split(" s")[0])
    assert abs(ts - predicted) < 0.005, (ts, law.fallback)
    monkeypatch.setattr(armfit._AsMade, "sooner", lambda *a: None)
    switched, ts2, _ = _drawn(1.0046, 0.0659, 0.0, 0.2906)
    assert switched.phase == "fitted"
    assert ts2 > ts + 0.05, (ts2, ts)


def test_a_switch_after_the_plans_end_is_planned_and_predicted(physical):
    """A handover that puts the switch after the plan's end (0.9 s into a 0.806 s move, the arm
    at x 1.1): the job plans the remainder and predicts the plan as made from there (no torque
    after its end) without failing, and the move settles."""
    c, p, plan = physical
    p2 = dict(p)
    p2.update(_omega_scaled(p2, 1.1))
    setup = Setup.from_params(dict(c), p2, scenario="planned")
    law = AdaptiveMove(setup.config, plan, handover=0.7)
    setup.plant.reset()
    tr = run_closed_loop(law, setup.plant, setup.reference, 3.0)
    assert law.n_switch > plan.u.size
    assert law.fallback is None or "failed" not in law.fallback, law.fallback
    assert law.result is not None and law.result.switch_at == law.n_switch
    assert np.isfinite(settling_time(tr.t, tr.tip_true - plan.target, 1e-3))


def test_the_remainder_starts_where_the_samples_say_the_arm_started(physical):
    """The physical link from the plant's start (the paper's X(0): the modes deflected 1-2 mrad
    and moving), not the plan's rest: the least squares behind the fit's residual give that
    start back from 0.2 s of noise-free samples, and the remainder planned from it ends the true
    arm at rest on the target, where the one planned from the plan's start leaves it off."""
    from flexlink_control.core.planning.adaptive import fitted_start

    _, p, plan = physical
    X0 = np.asarray(p["initial_state"], dtype=float)
    ss = state_space(plan.modal)
    Ad, Bd = ss.discretize(plan.dt)
    n = 200
    x = X0.copy()
    y = np.empty((n + 1, 2))
    for k in range(n + 1):
        y[k] = ss.C @ x
        if k < n:
            x = Ad @ x + Bd[:, 0] * plan.u[k]
    x0, sd, load = fitted_start(plan.modal, plan.dt, y[:, 0], y[:, 1], plan.u[:n])
    np.testing.assert_allclose(x0, X0, atol=1e-8)
    assert abs(load) < 1e-8 and np.all(sd < 1e-6)

    def left(branch):  # the true arm driven by the branch: its distance from rest at the target
        x = X0.copy()
        for v in branch.u:
            x = Ad @ x + Bd[:, 0] * v
        rest = np.zeros_like(x)
        rest[0] = plan.target
        return float(np.max(np.abs(x - rest)))

    fitted = left(branch_plan(plan, plan.modal, 500, x0=x0))
    assumed = left(branch_plan(plan, plan.modal, 500))
    assert fitted < 1e-6, fitted
    assert assumed > 100 * max(fitted, 1e-7), (assumed, fitted)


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
    N moved with the scale (a slower arm: the power 1.5 tried first) passes every check the
    config requires, and the move is re-planned."""
    c, p, plan = _arm("table1")
    ts, law = _move(c, p, plan, 0.85)
    assert law.fallback is None and law.observer_exponent == 1.5
    assert ts <= 1.0, ts
    # with N as given only, the move goes on as planned with the design as given, and says why
    monkeypatch.setattr(armfit, "OBSERVER_EXPONENTS", (0.0,))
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


# ---------------------------------------------------------------- the fit as a job (fo_smc's)
class _Later:
    """A future done only after ``polls`` calls of done() (a fit that takes that many periods),
    or never (polls None)."""

    def __init__(self, value, polls):
        self.value, self.polls = value, polls

    def done(self):
        if self.polls is None:
            return False
        self.polls -= 1
        return self.polls < 0

    def result(self):
        if isinstance(self.value, Exception):
            raise self.value
        return self.value


def _payload_setup(physical, m=0.03):
    from flexlink_control.tools.compare.scenarios import _payload

    c, p, plan = physical
    p2 = dict(p)
    p2.update(_payload(p2, m))
    return Setup.from_params(dict(c), p2, scenario="planned"), plan


def _same_as_refitted(setup, plan, tr, n_id, n_sw):
    """The commands of ``tr`` from sample ``n_sw`` on are those of the fit of its first
    ``n_id`` periods, its law stepped through every sample with the torque that acted
    (recomputed from the trajectory alone); returns the fit."""
    from flexlink_control.core.assembly.armfit import replan

    fit = replan(
        setup.config,
        plan,
        tr.theta_c[: n_id + 1],
        tr.theta_t[: n_id + 1],
        tr.u[:n_id],
        reported=True,
        n_switch=n_sw,
    )
    fit.law.reset()
    u = [
        fit.law.step(
            tr.theta_c[k],
            tr.theta_t[k],
            *fit.reference.full(k * plan.dt),
            effort=tr.u[k - 1] if k else None,
        ).u_applied
        for k in range(tr.t.size)
    ]
    np.testing.assert_allclose(tr.u[n_sw:], np.array(u)[n_sw:], rtol=0, atol=1e-12)
    return fit


def _run(setup, law, duration=1.5):
    from flexlink_control.sim.simulate import run_closed_loop_timed

    setup.plant.reset()
    return run_closed_loop_timed(
        law, setup.plant, setup.reference, duration, setup.plant_config.faults, delay=0
    )


@pytest.mark.parametrize("polls", [0, 37, 299])
def test_a_fit_done_elsewhere_during_the_handover_is_the_inline_one(physical, polls):
    """The fit run as a job that is done `polls` periods after it started (the catch-up of the
    fitted law spread over the periods left, CATCH_UP a period, the rest at the switch): the
    commands are the inline fit's, bit for bit, and the rest is switched in at identify +
    handover."""
    setup, plan = _payload_setup(physical)
    inline = AdaptiveMove(setup.config, plan, handover=0.3)
    ref = _run(setup, inline)
    law = AdaptiveMove(setup.config, plan, handover=0.3)
    jobs = []

    def submit(fn, *a, **kw):
        assert kw["started"] is not None and len(kw["slots"]) == SLOTS  # on the wall clock
        kw["started"] = None  # (a job as fast as its first slot)
        jobs.append(_Later(fn(*a, **kw), polls))
        return jobs[-1]

    law.submit, law.wait = submit, False
    tr = _run(setup, law)
    assert len(jobs) == 1 and law.phase == "fitted" and law.switched_at == 500
    assert inline.switched_at == 500
    np.testing.assert_array_equal(tr.u, ref.u)
    assert "switched in at 0.500 s" in law.take_news()
    assert law.take_news() is None  # said once
    # the same, recomputed from the trajectory: the fit of its first 0.2 s, its law stepped
    # through every sample with the torque that acted

    _same_as_refitted(setup, plan, tr, law.n_identify, law.n_switch)


def test_a_fit_not_done_at_the_handover_leaves_the_plan_as_made_without_a_kick(physical):
    """A fit not done by the last slot of the switch (on the wall clock: not waited for): the
    plan's torques (zero after its end) up to that slot, then FO-SMC of the design as given on
    the plan as made, its observer stepped through every sample from the first (recomputed here
    from the trajectory: the same commands), and said; the fit done later says how long it took."""
    from flexlink_control.core.assembly import build_controller
    from flexlink_control.core.planning.reference import PlannedReference

    setup, plan = _payload_setup(physical)
    law = AdaptiveMove(setup.config, plan, handover=0.3)
    job = []

    def submit(fn, *a, **kw):
        job.append(_Later(fn(*a, **kw), None))
        return job[0]

    law.submit, law.wait = submit, False
    tr = _run(setup, law, 2.0)
    assert law.phase == "as planned" and "not done by its last slot" in law.fallback
    n_sw = law.slots[-1]
    assert n_sw == law.n_switch + (SLOTS - 1) * 100
    u_open = np.concatenate([plan.u, np.zeros(n_sw)])[:n_sw]
    np.testing.assert_array_equal(tr.u[:n_sw], np.clip(u_open, -0.5, 0.5))
    own = build_controller(law.own_design, dataclasses_planned(setup.config))
    pref = PlannedReference(plan, law.own_design)
    own.reset()
    u = []
    for k in range(tr.t.size):
        r = own.step(
            tr.theta_c[k],
            tr.theta_t[k],
            *pref.full(k * plan.dt),
            effort=tr.u[k - 1] if k else None,
        )
        u.append(r.u_applied)
    np.testing.assert_allclose(tr.u[n_sw:], np.array(u)[n_sw:], rtol=0, atol=1e-12)
    job[0].polls = 0  # the fit is done now
    assert "not done by its last slot" in law.take_news()
    law.step(tr.theta_c[-1], tr.theta_t[-1], effort=tr.u[-1])
    assert "was done" in law.take_news() and law.arm is not None


def dataclasses_planned(cfg):
    import dataclasses

    return dataclasses.replace(cfg, reference=dataclasses.replace(cfg.reference, mode="planned"))


def test_a_gap_or_a_failed_fit_leaves_the_plan_as_made_and_says_why(physical):
    setup, plan = _payload_setup(physical)
    law = AdaptiveMove(setup.config, plan, handover=0.3)
    y = tuple(plan.x[0][[0, 0]])
    for k in range(50):
        law.reference.full(k * plan.dt)
        law.step(*y, effort=0.0)
    law.reference.full(60 * plan.dt)  # ten samples lost
    law.step(*y, effort=0.0)
    assert law.phase == "as planned" and "sample 60 came where 50 was due" in law.fallback
    law = AdaptiveMove(setup.config, plan, handover=0.3)
    law.submit = lambda fn, *a, **kw: _Later(RuntimeError("the planner died"), 0)
    law.wait = False
    _run(setup, law, 0.6)
    assert (
        law.phase == "as planned"
        and "the fit failed: RuntimeError: the planner died" in law.fallback
    )


def test_a_law_made_in_another_process_steps_as_the_one_it_was(physical):
    """FO-SMC pickled mid-run (the fit's law comes from the planner process so): its next steps
    are the original's, bit for bit (a pickled view is an array of its own: the observer's
    state would no longer be updated)."""
    import pickle

    setup, plan = _payload_setup(physical)
    a = setup.controller
    a.reset()
    ref = setup.reference
    for k in range(30):
        a.step(0.4 + 1e-4 * k, 0.4, *ref.full(k * plan.dt), effort=0.1)
    b = pickle.loads(pickle.dumps(a))
    for k in range(30, 60):
        ra = a.step(0.4 + 1e-4 * k, 0.4, *ref.full(k * plan.dt), effort=0.1)
        rb = b.step(0.4 + 1e-4 * k, 0.4, *ref.full(k * plan.dt), effort=0.1)
        assert ra == rb


def test_a_fit_that_takes_longer_takes_a_later_slot_and_is_right_there(physical):
    """On the wall clock the job takes the first slot it can still make: here 0.25 s had gone
    when it started (its sample's clock set back), so the rest is switched in at a later slot,
    planned from the state predicted for that one (the open-loop part goes on until then): the
    commands after it are the fitted law's recomputed from the trajectory, and the move
    settles sooner than the plan as made."""
    import time

    setup, plan = _payload_setup(physical)
    law = AdaptiveMove(setup.config, plan, handover=0.3)

    def submit(fn, *a, **kw):
        kw["started"] = time.monotonic() - 0.25
        return _Later(fn(*a, **kw), 0)

    law.submit, law.wait = submit, False
    tr = _run(setup, law, 3.0)
    assert law.phase == "fitted" and law.switched_at in law.slots[1:], law.switched_at
    fit = _same_as_refitted(setup, plan, tr, law.n_identify, law.switched_at)
    assert fit.switch_at == law.switched_at
    ts = settling_time(tr.t, tr.tip_true - plan.target, 1e-3)
    assert ts < 2.0, ts  # the plan as made: 2.658 s


def _guarded(physical, m, handover, freeze=None, n=4000, guard_polls=0):
    """The re-planned move on a tip mass ``m`` through the node's loop (``SafeLoop``, its
    consistency monitor of the design model and its brake), the torque acting a period late
    as plant_sim's in real time, the driver reporting it; the fit's result pickled (as it comes
    from the planner process). ``freeze``: from that sample on, the driver repeats its last
    message. ``guard_polls``: the guards' job is done after that many periods. Returns (loop,
    law, true tip angle, largest |d_hat| after the switch, the sample the guards changed at)."""
    import concurrent.futures
    import pickle

    from flexlink_control.core.assembly import build_monitor
    from flexlink_control.core.guards.monitor import MonitorConfig
    from flexlink_control.core.guards.safety import SafeLoop, SafetyConfig

    setup, plan = _payload_setup(physical, m)
    law = AdaptiveMove(setup.config, plan, handover=handover)
    law.set_delay_periods(1)

    def submit(fn, *a, **kw):
        result = pickle.loads(pickle.dumps(fn(*a, **kw)))
        if fn is fitted_guards:
            return _Later(result, guard_polls)
        done = concurrent.futures.Future()
        done.set_result(result)
        return done

    law.submit = submit
    mon = build_monitor(setup.config, MonitorConfig())
    loop = SafeLoop(law, SafetyConfig(watchdog_timeout=0.01), mon, move=law.reference.envelope())
    plant, dt = setup.plant, plan.dt
    plant.reset()
    tips, d_after, held, before, u, changed = [], 0.0, None, 0.0, 0.0, None
    for k in range(n):
        tips.append(float(plant.ss.tip_row @ plant.x))
        yc, yt = plant.measure()
        effort = plant.torque if k else None
        if freeze is not None and k >= freeze:
            yc, yt, effort = held
        held = (yc, yt, effort)
        ref = law.reference.full(k * dt)
        u, _ = loop.on_measurement(k * dt, k * 1_000_000, yc, yt, ref, effort)
        loop.feed_monitor()
        if changed is None and loop.monitor is not mon:
            changed = k
        if law.switched_at is not None and loop.stopped is None:
            d_after = max(d_after, abs(loop.monitor.d_hat))
        plant.hold(before)  # the command of the sample before acts (a period late)
        before = u
    return loop, law, np.array(tips), d_after, changed


def test_after_the_switch_the_monitor_judges_on_the_arm_fitted(physical):
    """A 0.05 kg payload the design does not know, the rest switched in at the third slot
    (0.8 s): the design model's monitor reads the payload's inertia as an input disturbance and
    stopped this move (-0.43 N m beyond 0.4 N m at 1.07 s, the false stop seen in real time).
    The fit makes the monitor and the brake again on the arm it found, fed the same samples,
    and the loop takes them at the switch: the move is not stopped and settles, the estimated
    disturbance after the switch a small part of the limit (measured 0.004 N m)."""
    loop, law, tip, d_after, changed = _guarded(physical, 0.05, 0.6, n=3000)
    assert law.switched_at == 800 and changed == 800, (law.switched_at, law.fallback, changed)
    assert loop.stopped is None, loop.stopped
    assert loop.monitor.nz == loop.brake.monitor.nz and loop.brake.monitor is loop.monitor
    assert d_after < 0.1 * loop.monitor.limit, d_after
    ts = settling_time(np.arange(tip.size) * 1e-3, tip - law.plan.target, 1e-3)
    assert ts < 1.5, ts


def test_a_freeze_after_the_switch_is_braked_to_rest_on_the_arm_fitted(physical):
    """The driver freezes 0.5 s after the switch (1.0 s into the move on the 0.05 kg payload):
    the frozen-source watch of the fitted arm's monitor trips, and its brake, on the fitted
    arm's model, leaves the arm at rest (tip range over the last second 0.2 mrad measured; the
    design model's brake left it swinging 42 mrad, 0.13 rad from where it froze)."""
    loop, law, tip, _, _ = _guarded(physical, 0.05, 0.3, freeze=1000)
    assert law.switched_at == 500
    assert loop.stopped is not None and "frozen" in loop.stopped, loop.stopped
    assert abs(tip[-1] - tip[1000]) < 0.02, tip[-1] - tip[1000]
    last = tip[-1000:]
    assert last.max() - last.min() < 1e-3, last.max() - last.min()


def test_a_monitor_made_in_another_process_filters_as_the_one_it_was():
    """The consistency monitor pickled mid-run (the fitted arm's comes from the planner
    process): fed the same samples, its state and its output are the original's bit for bit."""
    import pickle

    from flexlink_control.core.assembly import build_monitor
    from flexlink_control.core.guards.monitor import MonitorConfig

    c = load_params_file(config_path("physical/fo_smc_planned.yaml"), "fo_smc")
    a = build_monitor(c, MonitorConfig())
    a.reset((0.4, 0.4))
    for k in range(30):
        a.feed(0.4 + 1e-4 * k, 0.4, 0.1)
    b = pickle.loads(pickle.dumps(a))
    assert b.q == a.q
    for k in range(30, 60):
        a.feed(0.4 + 1e-4 * k, 0.4, 0.1)
        b.feed(0.4 + 1e-4 * k, 0.4, 0.1)
        a.refeed(0.05)
        b.refeed(0.05)
        assert a.y_hat() == b.y_hat() and a.d_hat == b.d_hat
    np.testing.assert_array_equal(a.z, b.z)


def test_guards_made_after_the_switch_are_caught_up_and_handed_over_exactly(physical):
    """The guards' job done 0.4 s after it started (0.1 s after the switch at 0.5 s): the loop
    judges with the design model's monitor until the fitted arm's is fed every sample it has not
    seen (8 a period), then hands over; at the end that monitor's state is the one of guards
    handed over at the switch, to rounding (the catch-up feeds each sample once, in order)."""
    at_once = _guarded(physical, 0.05, 0.3, n=1500)
    late = _guarded(physical, 0.05, 0.3, n=1500, guard_polls=400)
    assert at_once[4] == 500 and late[1].switched_at == 500
    assert 600 < late[4] < 700, late[4]  # caught up 7 samples a period after its job: ~657
    assert late[0].stopped is None and late[0].brake.monitor is late[0].monitor
    np.testing.assert_allclose(late[0].monitor.z, at_once[0].monitor.z, rtol=0, atol=1e-12)
