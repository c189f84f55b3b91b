"""The safety logic around the law (core, no ROS)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from flexlink_control.assembly import build_controller, build_design
from flexlink_control.params import load_params_file
from flexlink_control.resources import config_path
from flexlink_control.safety import SafeLoop, SafetyConfig

REF = (math.pi / 4, 0.0, 0.0)
MS = 1_000_000


@pytest.fixture()
def loop():
    c = load_params_file(config_path("fo_smc.yaml"), "fo_smc")
    d = build_design(c)
    return SafeLoop(build_controller(d, c), SafetyConfig(watchdog_timeout=0.01, max_jump=0.5))


def feed(loop, k, y=(0.4, 0.4), t=None):
    return loop.on_measurement(k * 1e-3 if t is None else t, k * MS, y[0], y[1], REF)


def test_bad_samples_rejected_counted_state_untouched(loop):
    for k in range(5):
        feed(loop, k)
    eta = loop.controller.eta.copy()
    last = loop.last_command
    cases = [
        ((float("nan"), 0.4), 5, "non_finite"),
        ((0.4, float("inf")), 5, "non_finite"),
        ((0.4, 0.4), 4, "stamp_repeated"),
        ((0.4, 0.4), 3, "stamp_out_of_order"),
        ((0.4 + 0.6, 0.4), 5, "implausible_jump"),
    ]
    for y, k, reason in cases:
        u, stepped = feed(loop, k, y)
        assert not stepped and u == last, reason
        np.testing.assert_array_equal(loop.controller.eta, eta)
    for _, _, reason in cases:
        assert loop.count.rejected[reason] >= 1
    assert loop.count.rejected["non_finite"] == 2
    u, stepped = feed(loop, 5)
    assert stepped and math.isfinite(u)


def test_watchdog_trips_and_reinitialises(loop):
    for k in range(10):
        feed(loop, k)
    assert not loop.check_watchdog(0.009 + 0.009)
    assert loop.check_watchdog(0.009 + 0.0101)
    assert loop.last_command == 0.0 and loop.count.watchdog_trips == 1
    assert loop.status(0.03)[0] == 2
    # Measurements return after a long gap (the arm moved): the observer restarts from them.
    y = (0.6, 0.61)
    u, stepped = feed(loop, 500, y)
    assert stepped and not loop.watchdog_tripped and loop.count.reinitialisations == 1
    c = loop.controller
    # eta after one step from a fresh start = N eta0 + L y + H u with eta0 = T C^+ y
    d_eta0 = c._x0_map @ np.array(y)
    expected = c.observer.N @ d_eta0 + c.observer.L @ np.array(y) + c.observer.H[:, 0] * u
    np.testing.assert_allclose(c.eta, expected, rtol=1e-12)


def test_watchdog_not_armed_before_first_measurement(loop):
    assert not loop.check_watchdog(100.0)


def test_position_limit_latches_safe_stop(loop):
    loop.config = SafetyConfig(watchdog_timeout=0.01, max_jump=10.0)
    feed(loop, 0)
    u, stepped = feed(loop, 1, (0.4, 3.2))  # tip beyond pi
    assert not stepped and u == 0.0 and loop.stopped and loop.count.limit_stops == 1
    u, stepped = feed(loop, 2, (0.4, 0.4))  # back inside: still stopped (latched)
    assert not stepped and u == 0.0
    assert loop.status(0.003)[0] == 2
    loop.clear_stop()
    u, stepped = feed(loop, 3, (0.4, 0.4))
    assert stepped


@pytest.mark.filterwarnings("ignore:invalid value encountered")
def test_non_finite_torque_never_returned(loop):
    feed(loop, 0)
    # Poison the observer state from outside: the loop must not pass the result on.
    loop.controller._w[2:] = np.inf
    u, stepped = feed(loop, 1)
    assert u == 0.0 and loop.count.non_finite_torque == 1
    u, stepped = feed(loop, 2)
    assert stepped and math.isfinite(u)


def test_short_gap_resumes_without_reinit(loop):
    for k in range(10):
        feed(loop, k)
    assert loop.check_watchdog(0.009 + 0.02)
    eta = loop.controller.eta.copy()
    c = loop.controller
    u, stepped = feed(loop, 40, (0.41, 0.41), t=0.04)  # a 31 ms gap: shorter than reinit_after
    assert stepped and loop.count.reinitialisations == 0 and loop.count.resumed_without_reinit == 1
    # the observer continued from its own state, not from the rest state
    y = np.array([0.41, 0.41])
    expected = c.observer.N @ eta + c.observer.L @ y + c.observer.H[:, 0] * u
    np.testing.assert_allclose(c.eta, expected, rtol=1e-12)


def test_source_lock_first_source_with_joints_wins():
    from flexlink_control.safety import SourceLock

    lock = SourceLock(silence=0.01)
    # a gripper driver speaks first: no lock, ignored
    assert lock.classify(b"grip", False, 0.000) == lock.IGNORE and not lock.locked
    assert lock.classify(b"arm", True, 0.001) == lock.ACCEPT and lock.source == b"arm"
    assert lock.classify(b"grip", False, 0.002) == lock.IGNORE
    # a second source of hub/tip is refused while the locked one speaks
    assert lock.classify(b"sim", True, 0.003) == lock.FOREIGN
    assert lock.classify(b"arm", True, 0.004) == lock.ACCEPT
    # the locked source without the joints is still the locked source (the loop rejects it)
    assert lock.classify(b"arm", False, 0.005) == lock.ACCEPT
    assert lock.classify(b"sim", True, 0.0149) == lock.FOREIGN  # silent 9.9 ms < 10 ms
    # silent for longer than the watchdog time: the lock moves
    assert (
        lock.classify(b"sim", True, 0.0151) == lock.ACCEPT
        and lock.source == b"sim"
        and lock.moves == 1
    )
    assert lock.classify(b"arm", True, 0.016) == lock.FOREIGN
    lock.reset()
    assert lock.classify(b"arm", True, 1.0) == lock.ACCEPT and lock.source == b"arm"


def test_foreign_source_counted_and_reported_as_error(loop):
    loop.refuse_foreign(1.0, "publisher ab sends hub/tip")
    assert loop.count.rejected["foreign_source"] == 1
    level, msg = loop.status(1.5)
    assert level == 2 and "measurement conflict: publisher ab" in msg
    assert loop.status(2.1)[0] != 2  # a second after the last conflict
