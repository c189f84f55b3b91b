"""The consistency monitor and the controlled stop, on the simulated plant (no ROS).

The loop here is the node's: every measurement through :class:`SafeLoop` (with the monitor),
its command to the plant, one period per sample.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from flexlink_control.core.assembly import build_monitor
from flexlink_control.core.guards.monitor import ConsistencyMonitor, MonitorConfig
from flexlink_control.core.guards.safety import SafeLoop, SafetyConfig
from flexlink_control.sim.loader import Setup
from flexlink_control.sim.simulate import run_closed_loop

MS = 1_000_000  # ns


def _setup(arm: str = "", scenario: str = "regulation", **plant) -> Setup:
    return Setup.from_files(
        f"config/{arm}fo_smc.yaml",
        f"config/{arm}plant_sim.yaml",
        scenario=scenario,
        plant_overrides=plant or None,
    )


class _Reversed:
    """A law whose torque has the wrong sign (a loop made to diverge)."""

    def __init__(self, ctrl):
        self.c = ctrl
        self.u_max = ctrl.u_max

    @property
    def initialised(self):
        return self.c.initialised

    def reset(self, y=None):
        self.c.reset(y)

    def step(self, *a):
        r = self.c.step(*a)
        r.u_applied = -r.u_applied
        return r


def run_safe(
    s: Setup, duration: float, *, measure=None, law=None, safety=None, lost=None, driver=None
):
    """The node's loop offline. ``measure(k, yc, yt)`` may replace the measurement (a faulty
    source); with ``lost(k)`` given, the driver reports its torque (effort) and the commands of
    the samples where ``lost(k)`` is true never reach it, and ``measure(k, yc, yt, effort)``
    may replace the effort too (a third value). ``driver``: attributes of the loop's
    :class:`DriverCheck` to set. Returns (loop, commands, rigid angle, rigid velocity, trip
    index)."""
    mon = build_monitor(s.config, MonitorConfig())
    safety = SafetyConfig() if safety is None else safety
    loop = SafeLoop(law or s.controller, safety, mon, move=s.reference.envelope())
    for name, value in (driver or {}).items():
        setattr(loop.driver, name, value)
    s.plant.reset()
    s.controller.reset()
    nq = len(s.plant.x) // 2
    n = int(round(duration / s.plant.dt)) + 1
    us, th, vel = np.empty(n), np.empty(n), np.empty(n)
    trip = None
    held = 0.0
    for k in range(n):
        yc, yt = s.plant.measure()
        effort = None if lost is None else (s.plant.torque if k else 0.0)
        if measure is not None:
            y = measure(k, yc, yt) if lost is None else measure(k, yc, yt, effort)
            yc, yt, effort = y if len(y) == 3 else (*y, effort)
        u, _ = loop.on_measurement(
            k * s.plant.dt, k * 1_000_000, yc, yt, s.reference.full(k * 0.001), effort
        )
        if loop.stopped is not None and trip is None:
            trip = k
        th[k], vel[k] = s.plant.x[0], s.plant.x[nq]
        if lost is not None and lost(k):
            u = held
        held = u
        us[k] = s.plant.step(u)
    return loop, us, th, vel, trip


@pytest.mark.parametrize("arm", ["", "physical/", "practice_arm/"])
@pytest.mark.parametrize("scenario", ["regulation", "tracking"])
def test_monitor_does_not_act_on_a_healthy_loop(arm, scenario):
    """The shipped arms, both scenarios: no trip, and the commands are the plain loop's to the
    last bit (the monitor only watches)."""
    s = _setup(arm, scenario)
    loop, us, *_ = run_safe(s, 4.0)
    assert loop.stopped is None and loop.count.monitor_trips == 0
    assert loop.monitor.peak_ratio < 0.8, loop.monitor.peak_ratio
    s.plant.reset()
    ref = run_closed_loop(s.controller, s.plant, s.reference, 4.0)
    np.testing.assert_array_equal(us, ref.u)


@pytest.mark.parametrize("arm", ["", "physical/", "practice_arm/"])
def test_frozen_measurement_stops_the_arm_at_rest(arm):
    """The source keeps publishing its first sample (a frozen encoder): the monitor trips and
    the brake, on the model alone, stops the arm within 0.2 rad of where it was, at rest
    (issue 26's acceptance)."""
    s = _setup(arm)
    first = {}

    def frozen(k, yc, yt):
        first.setdefault("y", (yc, yt))
        return first["y"]

    loop, us, th, vel, trip = run_safe(s, 3.0, measure=frozen)
    assert trip is not None and "frozen" in loop.stopped, loop.stopped
    assert trip * 0.001 <= 0.1 + loop.monitor.detection_time() + 0.01
    assert abs(th[-1] - th[0]) < 0.2, (th[0], th[-1])
    assert abs(vel[-1]) < 0.02 and np.all(np.abs(vel[-500:]) < 0.02)
    assert abs(us[-1]) == loop.config.safe_torque == 0.0  # at rest: the safe torque
    assert "at rest" in loop.status(3.0)[1]
    assert np.all(np.abs(us) <= s.controller.u_max)


def test_stale_source_does_not_drive_the_arm_away():
    """The measurements are a stale simulator's [0, 0] while the real arm is at X(0) (pi/8):
    the law drives at u_max for nothing; the monitor stops it within 0.05 rad of its start."""
    s = _setup()
    loop, us, th, vel, trip = run_safe(s, 3.0, measure=lambda k, yc, yt: (0.0, 0.0))
    assert trip is not None
    # 0.061 rad here since the brake damps the link's modes as well (0.05 with the rigid-body
    # brake alone, which left a payload arm ringing: docs/safety.md)
    assert abs(th[-1] - th[0]) < 0.08 and np.max(np.abs(th - th[0])) < 0.08
    assert abs(vel[-1]) < 0.02


def test_diverging_loop_stops_within_half_a_radian_at_rest():
    """A law with the wrong sign runs the arm away from the target: the runaway rule trips, and
    the brake (on the measurements) stops it within 0.5 rad of where it tripped, at rest."""
    s = _setup()
    loop, us, th, vel, trip = run_safe(s, 4.0, law=_Reversed(s.controller))
    assert trip is not None and "runaway" in loop.stopped, loop.stopped
    assert np.max(np.abs(th[trip:] - th[trip])) < 0.5
    assert abs(vel[-1]) < 0.02 and "at rest" in loop.status(4.0)[1]


def test_position_limit_at_speed_is_a_controlled_stop():
    """The tip leaves its limit while moving at about 1 rad/s: the stop brakes it to rest
    (before, the safe torque of 0 N m let a frictionless link coast on)."""
    s = _setup()
    loop, us, th, vel, trip = run_safe(s, 3.0, safety=SafetyConfig(tip_limits=(-1.0, 0.6)))
    assert trip is not None and "position limit" in loop.stopped
    assert abs(vel[trip]) > 0.5  # it was moving
    assert abs(vel[-1]) < 0.02
    assert np.max(th[trip:]) - th[trip] < vel[trip] ** 2 / (2 * 0.5 / 0.169) + 0.1
    # the same stop without the monitor (monitor.enabled false): the old coasting
    loop2 = SafeLoop(s.controller, SafetyConfig(tip_limits=(-1.0, 0.6)))
    s.plant.reset()
    s.controller.reset()
    for k in range(3000):
        u, _ = loop2.on_measurement(
            k * 1e-3, k * 1_000_000, *s.plant.measure(), (math.pi / 4, 0, 0)
        )
        s.plant.step(u)
    assert abs(s.plant.x[len(s.plant.x) // 2]) > 0.5  # still moving


def test_detection_time_matches_the_filter():
    """detection_time is the filter's own step response: a unit disturbance step simulated
    through the filter equations crosses the limit when it says."""
    s = _setup()
    mon = build_monitor(s.config, MonitorConfig())
    assert mon.limit == pytest.approx(0.8 * s.controller.u_max)
    det = mon.detection_time()
    assert 0.02 < det < 0.1
    # simulate: plant = the monitor's own model, the measurement frozen, u = u_max
    mon.reset((0.0, 0.0))
    mon._armed_at = 0
    k = 0
    while mon.check(0.0, None) is None:
        mon.feed(0.0, 0.0, s.controller.u_max)
        k += 1
        assert k < 1000
    assert abs(k * mon.dt - det) <= 2 * mon.dt
    assert mon.detection_time(0.3) == math.inf  # below the limit: never


def test_monitor_filter_is_a_kalman_filter():
    """The gain is dlqe's: the error dynamics are stable and the estimate of a constant input
    disturbance on the model itself converges to it."""
    s = _setup()
    mon = build_monitor(s.config, MonitorConfig())
    F = mon.A - mon.L @ mon.C
    assert np.max(np.abs(np.linalg.eigvals(F))) < 1.0
    rng = np.random.default_rng(1)
    z = np.zeros(mon.nz)
    z[-1] = 0.07  # the true disturbance
    mon.reset((0.0, 0.0))
    for _ in range(3000):
        u = float(rng.uniform(-0.2, 0.2))
        y = mon.C @ z
        mon.feed(float(y[0]), float(y[1]), u)
        z = mon.A @ z + mon.B * u
    assert mon.d_hat == pytest.approx(0.07, abs=1e-3)


def test_monitor_rejects_a_bad_response_time():
    s = _setup()
    with pytest.raises(Exception, match="response_time"):
        ConsistencyMonitor(s.design.design_model, 0.001, 0.5, MonitorConfig(response_time=0.0))


@pytest.mark.slow
def test_no_false_trip_over_the_monte_carlo_of_the_shipped_design():
    """1000 plants drawn around the shipped one (frequencies, damping, inertia, noise, delay,
    disturbance, friction): the monitor, replayed on each loop, never trips (issue 26)."""
    from flexlink_control.sim.loader import controller_params, plant_params
    from flexlink_control.sim.montecarlo import PassRule, run_robustness

    cp, pp = controller_params("config/fo_smc.yaml"), plant_params("config/plant_sim.yaml")
    r = run_robustness(cp, pp, 1000, rule=PassRule.for_params(cp, pp))
    assert r["monitor_trips"] == 0, [x for x in r["results"] if x["monitor_trip_time"]][:3]
    assert r["monitor_peak"] < 1.0


def test_restarted_driver_whose_commands_arrive_late_is_not_a_fault():
    """A restarted driver reports its torque but applies none of the commands for its first
    0.4 s (its command subscription still being matched): the monitor waits until the driver
    has shown that it follows the commands, then judges; the arm settles."""
    s = _setup()
    loop, us, th, vel, trip = run_safe(s, 4.0, lost=lambda k: k < 400)
    assert trip is None, loop.stopped
    assert loop.driver.confirmed is True
    tip = float(s.plant.ss.C[1] @ s.plant.x)
    assert abs(tip - math.pi / 4) < 1e-3


def test_driver_that_never_applies_the_commands_is_a_fault():
    """A driver reports a torque of its own (a stale simulator reporting its 0 N m, its link
    ringing) while the law commands one: after 2 s of commanding, a controlled stop says so."""
    s = _setup()
    loop, us, th, vel, trip = run_safe(s, 4.0, lost=lambda k: True)
    assert trip is not None and "does not apply the commands" in loop.stopped, loop.stopped
    assert 1.9 < trip * 1e-3 < 2.3 and "repeated exactly" not in loop.stopped


@pytest.mark.parametrize("case", ["frozen", "rule off", "commands unmatched"])
def test_a_new_driver_frozen_from_its_first_sample_is_stopped_within_half_a_second(case):
    """A driver whose encoders are frozen from its first sample on (the same reading, and the
    same effort, with fresh stamps) while the arm takes the commands. It never shows that it
    applies the commands, so the frozen-source watch does not judge; before, the law pushed at
    u_max until confirm_timeout, 2 s (``rule off``: the paper's arm runs more than 5 rad). Now
    the hub, the tip and the effort repeating exactly for 0.5 s of commanding is a fault, braked
    on the model from the watch's prediction: the arm rests within 1 rad of its start (0.5 s at
    u_max and as long braking). Not while the node knows that the commands reach no subscriber
    (``commands unmatched``: a driver not yet listening, whose readings at rest repeat)."""
    s = _setup()
    held = {}

    def frozen(k, yc, yt, effort):
        held.setdefault("y", (yc, yt, effort))
        return held["y"]

    driver = {"rule off": {"frozen_timeout": math.inf}}.get(case)
    driver = {"commands_matched": False} if case == "commands unmatched" else driver
    loop, us, th, vel, trip = run_safe(s, 4.0, measure=frozen, lost=lambda k: False, driver=driver)
    assert trip is not None and "does not apply the commands" in loop.stopped, loop.stopped
    if case != "frozen":
        assert 1.9 < trip * 1e-3 < 2.3 and "repeated exactly" not in loop.stopped, trip
        if case == "rule off":
            assert abs(th[trip] - th[0]) > 5.0, th[trip] - th[0]
        return
    assert "repeated exactly" in loop.stopped and 0.5 < trip * 1e-3 < 0.55, trip
    assert abs(th[-1] - th[0]) < 1.0, th[-1] - th[0]
    assert np.ptp(th[-1000:]) < 1e-3 and abs(vel[-1]) < 1e-2, (np.ptp(th[-1000:]), vel[-1])


def test_effort_corrects_the_observer():
    """A command lost on the way (the driver holds the previous one) corrupts the observer's
    estimate unless it learns what acted: with the reported effort of the past period, the law's
    outputs are those of an observer fed the acted torques directly (to rounding)."""
    s = _setup()
    a = s.controller
    b = _setup().controller  # (a deepcopy would break the controller's preallocated views)
    c = _setup().controller  # no effort: what the loop did before
    s.plant.reset()
    a.reset()
    b.reset()
    c.reset()
    worst_c = 0.0
    rng = np.random.default_rng(3)
    held, effort = 0.0, None
    diffs = []
    for k in range(1500):
        yc, yt = s.plant.measure()
        ref = s.reference.full(k * 1e-3)
        ra = a.step(yc, yt, *ref, effort=effort)
        rb = b.step(yc, yt, *ref)
        rc = c.step(yc, yt, *ref)
        diffs.append(abs(ra.u - rb.u) + abs(ra.g1 - rb.g1))
        worst_c = max(worst_c, abs(rc.g1 - rb.g1))
        acted = held if rng.random() < 0.2 else ra.u_applied  # 20 % of the commands lost
        held = acted
        # b learns what acted at once; a only from the next measurement's effort
        b.eta[:] += b._H * (acted - rb.u_applied)
        b._fed = acted
        s.plant.step(acted)
        effort = s.plant.torque
    assert max(diffs) < 1e-9, max(diffs)
    # the first step is the same; from the second the effort's correction is a column of the
    # law's product (the sum taken in another order than b's: rounding, 3.7e-12 N m here)
    assert diffs[0] == 0.0 and diffs[1] < 1e-11 and len(diffs) == 1500
    assert worst_c > 1e-3, worst_c  # without it the estimate is off


@pytest.mark.parametrize("arm", ["", "physical/"])
def test_no_false_trip_over_the_comparison_scenarios(arm):
    """flexlink compare's scenarios (frequencies +-10 %, low damping, payload, noise up to
    1 mrad, disturbance, delay, friction) with FO-SMC: the monitor, replayed on each loop, never
    trips. Left out on the Table 1 arm: its 'payload' plant is not that arm with a payload but
    the paper's link from its physics (Table 1 has no mode shapes for another payload,
    docs/comparison.md), a different arm whose torque the monitor's model cannot explain (it
    trips there: docs/safety.md)."""
    from flexlink_control.sim.loader import controller_params, plant_params
    from flexlink_control.sim.simulate import run_closed_loop_fast
    from flexlink_control.tools.compare import SCENARIOS
    from flexlink_control.tools.compare.run import _setup

    cp = controller_params(f"config/{arm}fo_smc.yaml")
    pp = plant_params(f"config/{arm}plant_sim.yaml")
    peaks = {}
    names = [n for n in SCENARIOS if not (arm == "" and n == "payload")]
    for name in names:
        setup, duration = _setup(cp, pp, name)
        setup.plant.reset()
        tr = run_closed_loop_fast(setup.controller, setup.plant, setup.reference, duration)
        mon = build_monitor(setup.config, MonitorConfig())
        mon.reset_for_move((tr.theta_c[0], tr.theta_t[0]), setup.reference.envelope())
        peak, trip = mon.replay(tr.theta_c, tr.theta_t, tr.u, tr.theta_d)
        peaks[name] = round(peak, 3)
        assert trip is None, (name, peaks)
    assert len(peaks) == len(names) >= 10


@pytest.mark.parametrize("t_stop", [0.2, 0.35, 0.6])
def test_stop_request_mid_move_brakes_to_rest(t_stop):
    """A stop asked mid-move (fo_smc's SIGINT / SIGTERM) brakes the arm to rest within u_max,
    within 0.5 rad of where it was (issue 37's target), then commands the safe torque; it is not
    counted as a fault."""
    s = _setup()
    mon = build_monitor(s.config, MonitorConfig())
    loop = SafeLoop(s.controller, SafetyConfig(), mon, move=s.reference.envelope())
    s.plant.reset()
    s.controller.reset()
    nq = len(s.plant.x) // 2
    k_stop = int(round(t_stop / s.plant.dt))
    th, vel, us = [], [], []
    for k in range(3000):
        if k == k_stop:
            loop.stop_request("SIGINT: braking to rest before the process ends")
        yc, yt = s.plant.measure()
        u, _ = loop.on_measurement(k * 1e-3, k * 1_000_000, yc, yt, s.reference.full(k * 1e-3))
        us.append(s.plant.step(u))
        th.append(s.plant.x[0])
        vel.append(s.plant.x[nq])
    th, vel, us = np.array(th), np.array(vel), np.array(us)
    assert abs(vel[k_stop]) > 0.3  # it was moving
    assert np.max(np.abs(th[k_stop:] - th[k_stop])) < 0.5
    assert abs(vel[-1]) < 0.02 and np.all(np.abs(vel[-500:]) < 0.02)
    assert us[-1] == loop.config.safe_torque and np.all(np.abs(us) <= s.controller.u_max)
    assert not loop.braking and loop.count.faults == 0 and "SIGINT" in loop.stopped


@pytest.mark.parametrize(
    "at, periods",
    [(0.2, 60), (0.7, 30), (0.7, 150), (4.0, 150)],  # mid-move and at rest; 150 > reinit_after
)
def test_the_loop_settles_again_after_a_gap_with_the_watchdog(at, periods):
    """Issue 37: in a loaded real-time run the loop broke into a +-73 mrad oscillation at full
    torque after two watchdog trips. Offline, the node's loop (SafeLoop, monitor, the watchdog's
    safe torque after safety.watchdog_periods, resumed or restarted as safety.reinit_after says)
    with the measurements lost for ``periods`` from ``at`` s, mid-move or at rest: the watchdog
    trips, no stop, and the tip is back within 1 mrad, without saturating, by 3 s after the gap.
    The law itself always recovered; the monitor did not: resumed after a short gap it compared
    the first measurement with where the arm had been and stopped the arm ("does not answer the
    commands", 23 of 45 gaps of 11..95 ms mid-move) until it coasted through the lost periods
    (ConsistencyMonitor.coast, docs/safety.md)."""
    s = _setup()
    dt = s.plant.dt
    mon = build_monitor(s.config, MonitorConfig())
    cfg = SafetyConfig(watchdog_timeout=10 * dt)
    loop = SafeLoop(s.controller, cfg, mon, move=s.reference.envelope())
    s.plant.reset()
    s.controller.reset()
    k0, k1 = int(round(at / dt)), int(round(at / dt)) + periods
    n = k1 + int(3.0 / dt)
    tip, us = np.empty(n), np.empty(n)
    u = 0.0
    for k in range(n):
        yc, yt = s.plant.measure()
        if not k0 <= k < k1:
            u, _ = loop.on_measurement(
                k * dt, k * 1_000_000, yc, yt, s.reference.full(k * dt), s.plant.torque
            )
        elif loop.check_watchdog(k * dt):
            u = loop.last_command
        tip[k] = s.plant.ss.tip_row @ s.plant.x
        us[k] = s.plant.step(u)
    assert loop.count.watchdog_trips == 1 and loop.stopped is None, loop.stopped
    late = slice(n - 1000, n)
    target = s.reference.full(n * dt)[0]
    assert np.max(np.abs(tip[late] - target)) < 1e-3
    assert np.max(np.abs(us[late])) < 0.5 * s.config.control.u_max


@pytest.mark.parametrize("driver", ["positions", "with effort, next tick"])
@pytest.mark.parametrize("t_freeze", [0.3, 0.6, 0.9, 1.2])
def test_a_source_frozen_mid_move_is_braked_on_the_model_to_rest(t_freeze, driver):
    """A driver that goes on publishing its last sample with fresh stamps from ``t_freeze`` of
    the paper's move (accelerating, coasting, braking, settling): the frozen readings are seen
    within a few samples (the model, run open loop on the commands, predicts motion that the
    readings do not show), the link is braked on the model alone, and the arm ends within
    0.2 rad of the tip angle at the freeze and at rest: the tip's range over the last second
    below 1 mrad (issue 42's target, offline; before, the freeze at 1.2 s ran the arm 9.4 rad
    away and the one at 0.3 s 0.32 rad).

    ``with effort, next tick``: the driver as plant_sim behind test/relay_driver.py is, each
    command acting from the next tick (delay 1) and the effort reported, frozen with the readings
    (its message repeated). Before, the monitor took the frozen effort in place of the commands
    of the freeze's first samples, and the brake on the model left the arm drifting 2.4-3 mrad/s
    through the relaying driver in real time (the freeze at 0.9 s)."""
    delay = 1 if driver != "positions" else 0
    s = _setup(delay=delay)
    s.controller.set_delay_periods(delay)
    k_f = int(round(t_freeze / s.plant.dt))
    held = {}
    tips = []

    def frozen(k, yc, yt, *effort):
        tips.append(yt)  # the truth (the plant measures without noise here)
        if k >= k_f:
            return held["y"]
        held["y"] = (yc, yt, *effort)
        return held["y"]

    lost = (lambda k: False) if driver != "positions" else None
    loop, us, th, vel, trip = run_safe(s, 5.0, measure=frozen, lost=lost)
    tip = np.array(tips)
    assert trip is not None and "frozen" in loop.stopped, loop.stopped
    assert trip - k_f <= 25, trip - k_f  # the move near its end: 3 mrad takes longer
    assert abs(tip[-1] - tip[k_f]) < 0.2, (tip[k_f], tip[-1])
    last = tip[-1000:]
    assert last.max() - last.min() < 1e-3, last.max() - last.min()
    assert not loop.braking and not loop.brake.gave_up and "at rest" in loop.status(5.0)[1]
    assert np.all(np.abs(us) <= s.controller.u_max)


@pytest.mark.parametrize("t_stop", [0.2, 0.5])
def test_a_stop_on_a_payload_arm_with_friction_brakes_its_ringing_too(t_stop):
    """Ctrl-C mid-move on the payload preset with 0.005 N m of hub Coulomb friction: the brake
    damps the link's modes, not only the rigid body (before, the link was left ringing: the tip
    still moving at 0.075 rad/s 6 s later), and 'at rest' is decided only once the hub and the
    tip are: from then on both rates below 0.01 rad/s and each within 1 mrad (issue 42)."""
    s = _setup("payload_arm/", **{"friction.coulomb": 0.005})
    mon = build_monitor(s.config, MonitorConfig())
    loop = SafeLoop(s.controller, SafetyConfig(), mon, move=s.reference.envelope())
    s.plant.reset()
    s.controller.reset()
    k_stop = int(round(t_stop / s.plant.dt))
    n = 6000
    y = np.empty((n, 2))
    rest = None
    for k in range(n):
        if k == k_stop:
            loop.stop_request("SIGINT: braking to rest before the process ends")
        yc, yt = s.plant.measure()
        y[k] = yc, yt
        u, _ = loop.on_measurement(k * 1e-3, k * 1_000_000, yc, yt, s.reference.full(k * 1e-3))
        if k > k_stop and rest is None and not loop.braking:
            rest = k
        s.plant.step(u)
    assert rest is not None and not loop.brake.gave_up, loop.status(6.0)
    after = y[rest:]
    rates = np.abs(np.diff(after, axis=0)) / 1e-3
    assert rates.max() < 0.01, rates.max()
    assert np.all(after.max(axis=0) - after.min(axis=0) < 1e-3), after.max(0) - after.min(0)
    assert (rest - k_stop) * 1e-3 < 5.0


def test_a_gap_while_braking_on_the_model_does_not_restart_it():
    """The source freezes 0.6 s into the paper's move; 0.3 s into the brake on the model its
    driver stalls for 0.15 s (more than safety.reinit_after: the watchdog trips, and the brake's
    last command is held, as the node holds it through a gap of up to 0.2 s while braking on
    the model), then goes on repeating the frozen sample. The brake goes on from its model,
    coasted through the gap with that command: the arm ends at rest. (Seen in CI through a
    relaying driver: the return restarted the monitor from the frozen reading, the brake said
    'at rest' at once and the tip drifted 16.8 mrad over the last second.)"""
    s = _setup()
    dt = s.plant.dt
    mon = build_monitor(s.config, MonitorConfig())
    cfg = SafetyConfig(watchdog_timeout=10 * dt)
    loop = SafeLoop(s.controller, cfg, mon, move=s.reference.envelope())
    s.plant.reset()
    s.controller.reset()
    k_f, k_gap = 600, 900
    n_gap = 150
    held, tips = None, []
    u = 0.0
    for k in range(5000):
        yc, yt = s.plant.measure()
        tips.append(yt)
        if k >= k_f:
            yc, yt = held
        else:
            held = (yc, yt)
        if k_gap <= k < k_gap + n_gap:  # nothing arrives: the brake's last command held
            loop.check_watchdog(k * dt)
        else:
            u, _ = loop.on_measurement(k * dt, k * 1_000_000, yc, yt, s.reference.full(k * dt))
        s.plant.step(u)
    tip = np.array(tips)
    assert "frozen" in loop.stopped and loop.count.watchdog_trips == 1
    assert loop.count.reinitialisations == 0  # the stop's model is not restarted
    assert abs(tip[-1] - tip[k_f]) < 0.2, (tip[k_f], tip[-1])
    last = tip[-1000:]
    assert last.max() - last.min() < 1e-3, last.max() - last.min()
    assert not loop.braking and not loop.brake.gave_up


@pytest.mark.parametrize("t_freeze", [0.6, 1.2])
@pytest.mark.parametrize("watchdog", [True, False])
def test_a_stall_while_braking_on_the_model_runs_its_backlog_with_the_torque_held(
    t_freeze, watchdog
):
    """The source freezes (its driver repeats the last sample with the plant's stamps); 0.1 s
    into the brake on the model the driver (``watchdog``: fo_smc's watchdog trips after 10 ms
    and commands the safe torque) or fo_smc itself (no trip: the driver holds the brake's last
    command) stalls for 130 ms, and the 130 samples that waited then arrive at once, only the
    newest answered, as the node's loop does. The brake's model runs through the backlog with
    the torque the driver held, and the arm ends at rest. Before, every backlog sample stepped
    the model with a brake command the arm never got (the burst): through a relaying driver on
    the wall clock the arm drifted 80.6 mrad/s once (bench_relay_stops); here the arm moved
    0.25-1.25 rad after the freeze at 0.6 s, and drifted 2.2 and 28.7 mrad over the last second
    after the freeze at 1.2 s."""
    s = _setup(delay=1)
    s.controller.set_delay_periods(1)
    dt = s.plant.dt
    mon = build_monitor(s.config, MonitorConfig())
    cfg = SafetyConfig(watchdog_timeout=10 * dt)
    loop = SafeLoop(s.controller, cfg, mon, move=s.reference.envelope())
    s.plant.reset()
    s.controller.reset()
    k_f, n_stall = int(round(t_freeze / dt)), 130
    k_stall = held = trip = None
    tips, backlog, drv = [], [], [0.0]  # drv[k]: the driver's command after tick k

    def timing(j, sent=True):  # the torque over period j: what the driver had at tick j, as
        # the node's CommandLog tells it (None before the stop: the loop answers in time)
        return (sent, drv[j - 1], ()) if loop.stopped is not None else None

    for k in range(5000):
        yc, yt = s.plant.measure()
        tips.append(yt)
        effort = s.plant.torque if k else 0.0
        if k >= k_f:
            yc, yt, effort = held
        else:
            held = (yc, yt, effort)
        if trip is not None and k_stall is None:
            k_stall = trip + 100
        if k_stall is not None and k_stall <= k < k_stall + n_stall:
            backlog.append((k, yc, yt, effort))  # waits in the queue
            if watchdog and loop.check_watchdog(k * dt):
                drv[-1] = cfg.safe_torque
            drv.append(drv[-1])  # the driver holds what it got last
            s.plant.step(drv[-1])
            continue
        for j, a, b, e in backlog:  # their answers are not sent
            ref = s.reference.full(j * dt)
            loop.on_measurement(k * dt, j * MS, a, b, ref, e, timing(j, sent=False))
        backlog = []
        ref = s.reference.full(k * dt)
        u, _ = loop.on_measurement(k * dt, k * MS, yc, yt, ref, effort, timing(k))
        if loop.stopped is not None and trip is None:
            trip = k
        drv[-1] = u
        drv.append(u)
        s.plant.step(u)
    tip = np.array(tips)
    assert "frozen" in loop.stopped and loop.count.watchdog_trips == int(watchdog)
    assert abs(tip[-1] - tip[k_f]) < 0.2, (tip[k_f], tip[-1])
    last = tip[-1000:]
    assert last.max() - last.min() < 1e-3, last.max() - last.min()
    assert not loop.braking and not loop.brake.gave_up


def _blackout_run(into_brake: float, n_gap: int = 330, n_lost: int = 230):
    """The paper's move; its source freezes at 0.6 s (the driver repeats the last sample with
    the plant's stamps) and ``into_brake`` s into the brake on the model the middleware blacks
    out for ``n_gap`` periods both ways: the driver holds the command it had, fo_smc gets none
    of its samples and its watchdog trips (its safe torque reaches the driver with the end of the
    blackout, behind the answer to the newest sample, which is the one the driver takes); the
    first ``n_lost`` samples are lost, the rest arrive as a backlog. Returns (loop, tips, k_f)."""
    s = _setup(delay=1)
    s.controller.set_delay_periods(1)
    dt = s.plant.dt
    mon = build_monitor(s.config, MonitorConfig())
    loop = SafeLoop(s.controller, SafetyConfig(watchdog_timeout=10 * dt), mon)
    s.plant.reset()
    s.controller.reset()
    k_f, k_gap, held, tips, backlog, drv = 600, None, None, [], [], [0.0]
    for k in range(5000):
        yc, yt = s.plant.measure()
        tips.append(yt)
        effort = s.plant.torque if k else 0.0
        held = held if k >= k_f else (yc, yt, effort)
        if loop.stopped is not None and k_gap is None:
            k_gap = k + int(round(into_brake / dt))
        if k_gap is not None and k_gap <= k < k_gap + n_gap:
            if k >= k_gap + n_lost:
                backlog.append(k)
            loop.check_watchdog(k * dt)
            drv.append(drv[-1])  # the driver holds what it had
            s.plant.step(drv[-1])
            continue
        yc, yt, e = held
        for j in backlog:  # their answers are not sent
            ref = s.reference.full(j * dt)
            loop.on_measurement(k * dt, j * MS, yc, yt, ref, e, (False, drv[j - 1], ()))
        backlog = []
        timing = (True, drv[k - 1], ()) if loop.stopped is not None else None
        u, _ = loop.on_measurement(k * dt, k * MS, yc, yt, s.reference.full(k * dt), e, timing)
        drv[-1] = u  # drv[k]: the driver's command after tick k
        drv.append(u)
        s.plant.step(u)
    return loop, np.array(tips), k_f


@pytest.mark.parametrize("into_brake", [0.03, 0.4])
def test_a_blackout_while_braking_on_the_model_is_coasted_with_the_command_the_driver_held(
    into_brake,
):
    """A blackout of 330 ms while braking on the model (:func:`_blackout_run`), at u_max and
    near the brake's end: the model coasts through the 230 lost periods with the brake's last
    command, which the driver held, and the arm ends at rest. Coasted with the watchdog's safe
    torque after the trip (before), the model reached rest while the arm did not: through a
    relaying driver the blackout came near the brake's end (plant_sim held +0.01 N m, the
    brake's last command, for 320 ticks) and the arm was left turning at 20 mrad/s."""
    loop, tip, k_f = _blackout_run(into_brake)
    assert "frozen" in loop.stopped and loop.count.watchdog_trips == 1
    assert abs(tip[-1] - tip[k_f]) < 0.2, (tip[k_f], tip[-1])
    last = tip[-1000:]
    assert last.max() - last.min() < 1e-3, last.max() - last.min()
    assert not loop.braking and not loop.brake.gave_up


@pytest.mark.parametrize("same_source", [True, False])
def test_a_freeze_as_the_driver_resumes_after_a_long_gap_is_braked(same_source):
    """The relaying driver stalls for 150 ms (more than safety.reinit_after: the law restarts)
    0.9 s into the paper's move, and resumes frozen (its repeated message, effort included:
    seen through a loaded relay, the freeze began as it resumed). A stalled driver holds the
    command it had (its reads and writes stop together; the watchdog's safe torque reaches it
    with its return, behind the next answer): the monitor coasts through the gap with that
    command. Coasted with the safe torque after the trip, the model missed the arm's motion
    under the held torque, and the brake on it left the arm 0.59 rad away here; through the relay
    (a blackout of 336 ms, the freeze in it) the arm ran 3.37 rad. The driver had shown that it
    applies the commands, and the same driver (``SafeLoop.source``) keeps that: the frozen-source
    watch judges at once and the arm is braked on the model, within 0.2 rad and at rest. Before,
    the restart asked the driver to show it again, its frozen effort never could, the watch did
    not judge, and the law pushed at u_max for the 2 s of confirm_timeout: through the relay the
    arm ran 17-20 rad in 3 of 20 runs. A driver that is not the one that showed it (another
    source) still has to."""
    s = _setup(delay=1)
    s.controller.set_delay_periods(1)
    dt = s.plant.dt
    mon = build_monitor(s.config, MonitorConfig())
    cfg = SafetyConfig(watchdog_timeout=10 * dt)
    loop = SafeLoop(s.controller, cfg, mon, move=s.reference.envelope())
    loop.source = "relay"
    s.plant.reset()
    s.controller.reset()
    k_gap, n_gap = 900, 150
    held, tips, u = None, [], 0.0
    for k in range(4000):
        yc, yt = s.plant.measure()
        tips.append(yt)
        effort = s.plant.torque if k else 0.0
        if k >= k_gap:
            yc, yt, effort = held
        else:
            held = (yc, yt, effort)
        if k < k_gap + n_gap and k >= k_gap:
            loop.check_watchdog(k * dt)  # the driver holds u
        else:
            if k == k_gap + n_gap and not same_source:
                loop.source = "another driver"
            ref = s.reference.full(k * dt)
            u, _ = loop.on_measurement(k * dt, k * MS, yc, yt, ref, effort)
        s.plant.step(u)
    tip = np.array(tips)
    assert loop.count.reinitialisations == 1
    if not same_source:  # not judged: stopped only by the confirmation's timeout
        assert loop.stopped is not None and "does not apply the commands" in loop.stopped
        return
    assert loop.stopped is not None and "frozen" in loop.stopped, loop.stopped
    k_back = k_gap + n_gap
    assert abs(tip[-1] - tip[k_back]) < 0.2, (tip[k_back], tip[-1])
    last = tip[-1000:]
    assert last.max() - last.min() < 1e-3, last.max() - last.min()


@pytest.mark.parametrize("t_freeze", [0.3, 0.9, 1.2])
def test_a_late_command_of_the_brake_on_the_model_leaves_the_arm_at_rest(t_freeze):
    """Through a loaded relaying driver a command acts a period late now and then, which the
    brake on the model cannot see (the frozen message's effort is frozen too). The brake's first
    command reaches the arm a period late (the arm keeps the last one of the law for a period):
    the arm still ends at rest, because the open-loop brake slews its torque (u_max per 10 ms)
    instead of switching from +u_max to -u_max in one period; without the slew that one late
    command left the arm drifting 5.9 mrad/s (seen in real time, freeze at 0.3 s). Near rest
    (1.2 s) the brake starts in its damping phase: its torque slews from the law's last command
    too (before, its first command jumped 0.62 N m and one late left 3.75 mrad)."""

    def run(lost_at):
        s = _setup(delay=1)
        s.controller.set_delay_periods(1)
        k_f, held, tips = int(round(t_freeze / s.plant.dt)), {}, []

        def frozen(k, yc, yt, effort):
            tips.append(yt)
            if k >= k_f:
                return held["y"]
            held["y"] = (yc, yt, effort)
            return held["y"]

        loop, us, th, vel, trip = run_safe(s, 4.0, measure=frozen, lost=lambda k: k in lost_at)
        return loop, trip, np.array(tips), k_f

    _, trip, *_ = run(())
    loop, trip2, tip, k_f = run((trip,))
    assert trip2 == trip and "frozen" in loop.stopped
    last = tip[-1000:]
    assert last.max() - last.min() < 1e-3, last.max() - last.min()
    assert abs(tip[-1] - tip[k_f]) < 0.2


@pytest.mark.parametrize("share", [0.8, 0.5, 0.3])
def test_the_brake_on_the_model_reaches_rest_when_most_answers_are_withheld(share):
    """Through a loaded relaying driver on 2 cores, 47-81 % of the brake's answers were sent
    (the rest withheld: not at the phase of an answer in time, so their tick is not known) and
    the driver held the last command meanwhile. The model runs through the held periods exactly
    (``timing``), but the brake's LQR, designed with its rigid rate's time constant at 10 ms,
    hunted at +-u_max under the holds: offline, with half the answers sent, it had not reached
    rest 4.4 s after the freeze (and gave up in real time). With the time constant at 50 ms the
    arm ends at rest within 2 s of the freeze even with 30 % sent (1.1-1.2 s with all sent)."""
    rng = np.random.default_rng(1)
    s = _setup(delay=1)
    s.controller.set_delay_periods(1)
    mon = build_monitor(s.config, MonitorConfig())
    loop = SafeLoop(s.controller, SafetyConfig(), mon, move=s.reference.envelope())
    s.plant.reset()
    s.controller.reset()
    k_f, n = 600, 4001
    tips, held, acting = [], None, 0.0
    rest_at = None
    for k in range(n):
        yc, yt = s.plant.measure()
        effort = s.plant.torque if k else 0.0
        tips.append(s.plant.ss.tip_row @ s.plant.x)
        if k >= k_f:
            yc, yt, effort = held  # frozen, the effort too
        else:
            held = (yc, yt, effort)
        timing = None if loop.stopped is None else (bool(rng.random() < share), acting, [])
        u, _ = loop.on_measurement(
            k * 1e-3, k * 1_000_000, yc, yt, s.reference.full(k * 1e-3), effort, timing
        )
        if timing is None or timing[0]:
            acting = u  # sent: it acts over the next period (the driver's delay of one)
        s.plant.step(acting)
        if rest_at is None and loop.brake is not None and loop.brake.at_rest:
            rest_at = k
    tip = np.array(tips)
    assert loop.stopped is not None and "frozen" in loop.stopped, loop.stopped
    assert rest_at is not None and not loop.brake.gave_up, loop.status(4.0)[1]
    assert (rest_at - k_f) * 1e-3 < 2.0, rest_at
    assert abs(tip[-1] - tip[k_f]) < 0.2, (tip[k_f], tip[-1])
    last = tip[-1000:]
    assert last.max() - last.min() < 1e-3, last.max() - last.min()


def test_the_monitors_one_product_is_its_filter_and_prediction():
    """The monitor's per-sample product ([z; zp; C z] from one matrix) against its formulas
    written out (z' = (A - L C) z + B u + L y, zp' = A zp + B u restarted from z every window,
    the torque replaced by refeed, a gap coasted), over a move with the torque varied: within
    1e-12, and y_hat equal to C z to 1e-15 after every operation."""
    s = _setup()
    mon = build_monitor(s.config, MonitorConfig())
    A, B, C, L = mon.A, mon.B, mon.C, mon.L
    rng = np.random.default_rng(3)
    mon.reset((0.01, 0.02), distance=0.4)
    z, zp, kk = mon.z.copy(), mon.z.copy(), 0

    def period(u, y=None):
        nonlocal z, zp, kk
        if kk % mon._window == 0:
            zp = z.copy()
        residual = abs(z[0] - zp[0])
        zp = A @ zp + B * u
        z = A @ z + B * u if y is None else (A - L @ C) @ z + B * u + L @ np.asarray(y)
        kk += 1
        return residual

    for k in range(600):
        y = 0.4 * k / 600 + 1e-3 * rng.standard_normal(2)
        u = float(rng.uniform(-0.5, 0.5))
        mon.feed(float(y[0]), float(y[1]), u)
        assert mon.residual == pytest.approx(period(u, y), abs=1e-12)
        if k % 7 == 3:  # the torque that acted instead (a reported effort)
            mon.refeed(u + 0.01)
            zp, z = zp + B * 0.01, z + B * 0.01  # (the filter's torque column is B)
        if k == 400:  # a gap of three periods coasted
            mon.coast([0.1, 0.1, 0.0])
            for c in (0.1, 0.1, 0.0):
                period(c)
        np.testing.assert_allclose(mon.z, z, rtol=0, atol=1e-12)
        np.testing.assert_allclose(mon._zp, zp, rtol=0, atol=1e-12)
        np.testing.assert_allclose(mon.y_hat(), C @ mon.z, rtol=0, atol=1e-15)


def test_a_loop_that_feeds_its_monitor_after_the_send_is_the_same_loop():
    """defer_feed (the node's: the monitor's filter after the command is out): with the driver
    reporting its torque, every seventh answer withheld (a stall's backlog) and a tip frozen
    from 1.0 s (the monitor stops the arm), the commands, the monitor's state after every sample
    and the stop are those of the loop that feeds at once, bit for bit."""
    runs = []
    for defer in (False, True):
        s = _setup()
        mon = build_monitor(s.config, MonitorConfig())
        loop = SafeLoop(s.controller, SafetyConfig(), mon, s.reference.envelope(), defer)
        s.plant.reset()
        s.controller.reset()
        us, zs, frozen = [], [], None
        for k in range(1500):
            yc, yt = s.plant.measure()
            if k >= 1000:
                frozen = frozen or (yc, yt)
                yc, yt = frozen
            ref = s.reference.full(k * s.plant.dt)
            effort = s.plant.torque if k else 0.0
            u, stepped = loop.on_measurement(k * 1e-3, k * MS, yc, yt, ref, effort)
            if stepped and k % 7 == 3:
                u = loop.withhold()
            loop.feed_monitor()
            us.append(u)
            zs.append(mon.z.copy())
            s.plant.step(u)
        runs.append((np.array(us), np.array(zs), loop.stopped))
    (u0, z0, st0), (u1, z1, st1) = runs
    assert st0 is not None and "frozen" in st0, st0
    np.testing.assert_array_equal(u1, u0)
    np.testing.assert_array_equal(z1, z0)
    assert st1 == st0


FRICTION_ARM = Path(__file__).resolve().parent / "data" / "friction_arm"


@pytest.mark.parametrize("seed", [0, 2, 6, 7])
def test_a_healthy_arm_with_friction_and_a_coarse_encoder_is_not_stopped(seed):
    """Issue 43's first arm (hub friction, stiction, a 0.5 mrad encoder) with the design
    docs/your-arm.md's chain made for it, in the loop real time runs (each command acting from
    the next tick, 3 % of them lost): the hub creeps in steps of its encoder and the tip rests
    on one of its steps while the law's command wanders within the friction, and neither is a
    frozen source. Before, the fast rule stopped it in real time (the hub's reading repeated
    for 34 samples, 3.08 mrad predicted from a prediction uncertain by 3 mrad) and the drift
    rule offline in 3 of these 4 seeds (the tip's reading repeated 610-620 samples, 20 mrad
    predicted from a command that friction held)."""
    from flexlink_control.core.params import load_params_file

    s = Setup.from_files(
        FRICTION_ARM / "fo_smc.yaml", FRICTION_ARM / "plant_sim.yaml", plant_overrides={"delay": 1}
    )
    s.controller.set_delay_periods(1)
    held_by = load_params_file(FRICTION_ARM / "fo_smc.yaml", "fo_smc")["monitor.hub_friction"]
    mcfg = MonitorConfig(hub_friction=held_by)  # as the node reads it (monitor_config)
    assert held_by > 0.0
    late = np.random.default_rng(seed).random(9000) < 0.03
    mon = build_monitor(s.config, mcfg)
    loop = SafeLoop(s.controller, SafetyConfig(), mon, move=s.reference.envelope())
    s.plant.reset()
    s.controller.reset()
    held = 0.0
    tips = []
    for k in range(8001):
        yc, yt = s.plant.measure()
        effort = s.plant.torque if k else 0.0
        u, _ = loop.on_measurement(
            k * 1e-3, k * 1_000_000, yc, yt, s.reference.full(k * 1e-3), effort
        )
        if late[k]:
            u = held
        held = u
        s.plant.step(u)
        tips.append(yt)
    assert loop.stopped is None and loop.count.monitor_trips == 0, loop.stopped
    assert abs(tips[-1] - s.reference.full(8.0)[0]) < 1e-3  # and the move is done
