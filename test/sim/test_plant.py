"""The plant's hardware effects against closed forms: hub friction on a rigid link, the exact
sinusoidal disturbance, input delays, per-channel quantisation."""

from __future__ import annotations

import math

import numpy as np
import pytest

from flexlink_control.core.errors import ConfigError
from flexlink_control.core.model import modal_from_table
from flexlink_control.sim.plant import Friction, Plant

J = 0.1  # kg m^2
H = 1e-3  # s


def rigid(**kw) -> Plant:
    """A practically rigid link: one mode, decoupled from the hub (phi'(0) ~ 0)."""
    md = modal_from_table([500.0], [1e-9], [1e-9], J=J, length=1.0, zeta=0.05)
    kw.setdefault("x0", [0.0])
    x0 = kw.pop("x0")
    return Plant(md, H, x0, u_max=10.0, **kw)


def run(p: Plant, u, n):
    out = []
    for k in range(n):
        p.step(u(k) if callable(u) else u)
        out.append((p.x[0], p.hub_velocity))
    return np.array(out)


def test_coulomb_holds_at_rest_below_breakaway():
    p = rigid(friction=Friction(coulomb=0.02))
    xs = run(p, 0.019, 1000)  # |u| < coulomb for 1 s
    assert np.max(np.abs(xs)) < 1e-12 and p.stuck
    p = rigid(friction=Friction(coulomb=0.02, stiction=0.03))
    xs = run(p, -0.029, 1000)  # above coulomb, below the breakaway torque
    assert np.max(np.abs(xs)) < 1e-12


def test_breakaway_then_sliding_acceleration():
    # Above the breakaway torque the hub slides against Coulomb friction: w = (u - c) t / J.
    c, u = 0.02, 0.05
    p = rigid(friction=Friction(coulomb=c, stiction=0.03))
    xs = run(p, u, 500)
    t = H * np.arange(1, 501)
    np.testing.assert_allclose(xs[:, 1], (u - c) * t / J, rtol=0, atol=1e-10)
    np.testing.assert_allclose(xs[:, 0], 0.5 * (u - c) * t**2 / J, rtol=0, atol=1e-12)


def test_coulomb_stopping_time_and_distance():
    # From w0 with no torque: w = w0 - c t / J until t_stop = J w0 / c, then at rest for good.
    c, w0 = 0.02, 0.3
    p = rigid(friction=Friction(coulomb=c), x0=[0.0, 0.0, w0])
    xs = run(p, 0.0, 3000)
    t = H * np.arange(1, 3001)
    t_stop = J * w0 / c  # 1.5 s
    w_exact = np.maximum(w0 - c * t / J, 0.0)
    th_exact = np.where(t < t_stop, w0 * t - 0.5 * c * t**2 / J, 0.5 * J * w0**2 / c)
    np.testing.assert_allclose(xs[:, 1], w_exact, rtol=0, atol=1e-10)
    np.testing.assert_allclose(xs[:, 0], th_exact, rtol=0, atol=1e-10)
    assert p.stuck


def test_stop_inside_a_substep_is_located():
    # t_stop = 1.50025 s falls inside a sub-step (h/20 = 50 us): the position is still exact.
    c, w0 = 0.02, 0.30005
    p = rigid(friction=Friction(coulomb=c), x0=[0.0, 0.0, w0])
    run(p, 0.0, 2000)
    assert p.x[0] == pytest.approx(0.5 * J * w0**2 / c, abs=1e-10)
    assert abs(p.hub_velocity) < 1e-15 and p.stuck


def test_viscous_decay_rate():
    b, w0 = 0.05, 0.4
    p = rigid(friction=Friction(viscous=b), x0=[0.0, 0.0, w0])
    assert p.exact  # viscous friction is folded into A: no sub-steps
    xs = run(p, 0.0, 2000)
    t = H * np.arange(1, 2001)
    np.testing.assert_allclose(xs[:, 1], w0 * np.exp(-b * t / J), rtol=1e-9, atol=0)
    np.testing.assert_allclose(xs[:, 0], w0 * J / b * (1 - np.exp(-b * t / J)), rtol=1e-9)


def test_reversal_sticks_when_the_torque_cannot_break_away():
    # Moving against a constant torque below the breakaway: it stops once and stays.
    c, w0, u = 0.02, 0.1, -0.01
    p = rigid(friction=Friction(coulomb=c), x0=[0.0, 0.0, w0])
    xs = run(p, u, 2000)
    t_stop = J * w0 / (c - u)  # both decelerate it
    k = int(t_stop / H) + 2
    assert np.max(np.abs(xs[k:, 1])) < 1e-15 and np.ptp(xs[k:, 0]) < 1e-12


def test_sinusoidal_disturbance_is_exact():
    # A free rigid body under a sin(w t): theta = a / (J w^2) (w t - sin w t).
    a, f = 0.03, 7.0
    w = 2 * math.pi * f
    p = rigid(disturbance_amplitude=a, disturbance_frequency=f)
    xs = run(p, 0.0, 1000)
    t = H * np.arange(1, 1001)
    np.testing.assert_allclose(xs[:, 0], a / (J * w**2) * (w * t - np.sin(w * t)), atol=1e-12)
    np.testing.assert_allclose(xs[:, 1], a / (J * w) * (1 - np.cos(w * t)), atol=1e-11)


def test_whole_sample_delay_shifts_the_input():
    u = [0.1 * math.sin(0.01 * k) for k in range(400)]
    a = rigid(delay=2.0)
    b = rigid()
    for k in range(400):
        a.step(u[k])
        b.step(u[k - 2] if k >= 2 else 0.0)
        assert a.x == pytest.approx(b.x, abs=1e-12)


def test_fractional_delay_splits_the_period():
    # Delay 0.25 h: over each period the previous command for h/4, then the new one (exact ZOH).
    a = rigid(delay=0.25)
    a.step(0.2)
    t1 = 0.75 * H  # 0.2 N m acted for 3/4 of the period
    assert a.hub_velocity == pytest.approx(0.2 * t1 / J, abs=1e-12)
    assert a.x[0] == pytest.approx(0.5 * 0.2 * t1**2 / J, abs=1e-15)


def test_realtime_arrival_fractions():
    # advance(): a command arriving at 40 % of the period acts for the remaining 60 %.
    p = rigid()
    p.advance([(0.4, 0.3)])
    assert p.hub_velocity == pytest.approx(0.3 * 0.6 * H / J, abs=1e-12)
    p.advance([])  # no new command: the last one holds for the whole period
    assert p.hub_velocity == pytest.approx(0.3 * 1.6 * H / J, abs=1e-12)


def test_quantisation_per_channel():
    md = modal_from_table([20.0], [1.0], [0.5], J=J, length=1.0, zeta=0.05)
    p = Plant(md, H, [0.0123456, 0.001], quantization=(1e-3, 0.0))
    yc, yt = p.measure()
    assert yc == pytest.approx(round((0.0123456 + 0.001) / 1e-3) * 1e-3, abs=1e-15)
    assert yt == pytest.approx(0.0123456 + 0.001 * 0.5, abs=1e-15)


@pytest.mark.parametrize(
    "kw, match",
    [
        ({"friction": Friction(coulomb=0.02, stiction=0.01)}, "stiction"),
        ({"friction": Friction(coulomb=-1.0)}, "friction torques"),
        ({"delay": -1.0}, "delay"),
        ({"quantization": (1e-3, -1.0)}, "quantization"),
        ({"disturbance_frequency": -2.0}, "disturbance_frequency"),
    ],
)
def test_bad_plant_settings_refused(kw, match):
    with pytest.raises(ConfigError, match=match):
        rigid(**kw)


def test_friction_on_the_flexible_link_still_settles_the_hub():
    # The paper's 5-mode link at rest under a torque below the breakaway: nothing moves; above,
    # it moves, and without torque the hub stops while the link rings down.
    md = modal_from_table(
        [20.53, 55.88, 101.36, 177.66, 286.84],
        [32.8184, 10.4096, 6.1588, 3.8529, 2.4422],
        [0.3214, -1.6407, 2.4586, -2.3010, 2.1568],
        J=0.002 + 0.5 / 3,
        length=1.0,
        zeta=0.05,
    )
    p = Plant(md, H, [0.0], friction=Friction(coulomb=0.02))
    for _ in range(500):
        p.step(0.015)
    assert np.max(np.abs(p.x)) < 1e-12
    for _ in range(300):
        p.step(0.2)
    assert p.truth().theta_c > 0.01 and not p.stuck
    for _ in range(5000):
        p.step(0.0)
    assert p.stuck and abs(p.hub_velocity) < 1e-12 and np.all(np.isfinite(p.x))


def _substepped_only(plant, events=False):
    """The same plant with the whole-period paths switched off: every period on sub-steps, or
    (``events``) on the event path (runs of sub-steps at once between friction events)."""
    plant.paths = "events" if events else "substeps"
    return plant


@pytest.mark.parametrize(
    "over",
    [
        {"delay": 0.5},
        {"delay": 1.0},
        {"friction.coulomb": 0.003, "friction.viscous": 0.002},
        {"friction.coulomb": 0.02, "friction.stiction": 0.03, "delay": 0.3},
    ],
)
def test_whole_period_paths_agree_with_the_sub_steps(over):
    """Plant.period takes a period in one product where that is exact;
    against the sub-stepped path alone, the closed loop's tip agrees to rounding (a stick/slip
    decision at a boundary may flip on rounding, hence 1e-6 rad, not 1e-12)."""
    from flexlink_control.sim.loader import Setup
    from flexlink_control.sim.simulate import run_closed_loop

    runs = []
    for fast in (True, False):
        s = Setup.from_files(plant_overrides=over)
        if not fast:
            _substepped_only(s.plant)
        s.plant.reset()
        runs.append(run_closed_loop(s.controller, s.plant, s.reference, 3.0).tip_true)
    assert np.max(np.abs(runs[0] - runs[1])) < 1e-6


@pytest.mark.parametrize(
    "over",
    [
        {"friction.coulomb": 0.003, "friction.viscous": 0.002, "delay": 0.4},
        {"friction.coulomb": 0.02, "friction.stiction": 0.03, "delay": 0.3},
        {"friction.coulomb": 0.005, "disturbance": 0.01},
    ],
)
def test_event_path_agrees_with_the_sub_steps(over):
    """HubFriction.event_period takes the sub-steps between friction events (a reversal, a
    breakaway) as one product each: every period on it against every period on sub-steps, the
    closed loop's tip agrees to 1e-6 rad and the hub sticks at the same number of samples give or
    take rounding at a boundary."""
    from flexlink_control.sim.loader import Setup
    from flexlink_control.sim.simulate import run_closed_loop

    runs, stuck = [], []
    for events in (True, False):
        s = Setup.from_files(plant_overrides=over)
        _substepped_only(s.plant, events=events)
        s.plant.reset()
        n = 0
        step = s.plant.step

        def counting(u, step=step, s=s):
            nonlocal n
            r = step(u)
            n += s.plant.stuck
            return r

        s.plant.step = counting
        runs.append(run_closed_loop(s.controller, s.plant, s.reference, 3.0).tip_true)
        stuck.append(n)
    assert stuck[1] > 100  # the hub does stick in these runs (the events are exercised)
    assert abs(stuck[0] - stuck[1]) <= 5
    assert np.max(np.abs(runs[0] - runs[1])) < 1e-6


def test_short_zoh_series_is_the_exact_zoh():
    """LinearPropagation.short_zoh (the power series for the fraction of a sub-step at a
    reversal) against scipy's expm-based ZOH, on the 5-mode truth of the shipped plant and of
    a stiff arm."""
    from flexlink_control.core.model import zoh
    from flexlink_control.sim.loader import Setup

    for over in ({}, {"model.omega": [700.0, 2600.0, 6000.0, 11000.0, 17000.0]}):
        s = Setup.from_files(plant_overrides=dict(over, **{"friction.coulomb": 0.01}))
        p = s.plant
        rng = np.random.default_rng(1)
        hs = p.dt / p.substeps
        for _ in range(20):
            x = rng.standard_normal(p.nstates)
            h = float(rng.uniform(0.0, hs))
            Ah, Bh = zoh(p.linear.A, p.ss.B, h)
            ref = Ah @ x + Bh[:, 0] * 0.3
            got = p.linear.short_zoh(x, 0.3, h)
            assert got is not None
            np.testing.assert_allclose(got, ref, rtol=1e-12, atol=1e-13 * np.abs(ref).max())
