"""The safety logic around the law (core, no ROS)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from flexlink_control.core.assembly import build_controller, build_design
from flexlink_control.core.guards.safety import SafeLoop, SafetyConfig
from flexlink_control.core.params import load_params_file
from flexlink_control.core.resources import config_path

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


def test_source_lock_unnamed_needs_one_possible_source():
    """No guessing: the first lock only when the sender is the one publisher that may carry the
    joints; a gripper seen sending other joints does not count; a second sender while locked is
    a fault, a silent source's lock moves only to the only sender left."""
    from flexlink_control.core.guards.sourcelock import SourceLock

    lock = SourceLock(silence=0.01)
    lock.set_publishers({b"grip": "/gripper", b"arm": "/plant_sim", b"sim": "/stale_sim"})
    assert lock.classify(b"grip", False, -0.02) == lock.IGNORE and not lock.locked
    # the first lock listens for silence (0.01 s) for other senders before anything
    assert lock.classify(b"arm", True, -0.015) == lock.LISTEN and not lock.locked
    assert lock.classify(b"arm", True, -0.0051) == lock.LISTEN
    # a stale simulator and the real driver both in the graph: refused, both named
    assert lock.classify(b"sim", True, 0.001) == lock.AMBIGUOUS and not lock.locked
    assert "/plant_sim" in lock.message and "/stale_sim" in lock.message
    assert "/gripper" not in lock.message  # it sends other joints only
    assert lock.classify(b"arm", True, 0.002) == lock.AMBIGUOUS and not lock.locked
    # the stale one is gone from the graph, but was heard within silence: still refused
    lock.set_publishers({b"grip": "/gripper", b"arm": "/plant_sim"})
    assert lock.classify(b"arm", True, 0.003) == lock.AMBIGUOUS
    assert "2 sources send the joints" in lock.message and "/stale_sim" in lock.message
    # and not heard for longer: the real one is the only possible source
    assert lock.classify(b"arm", True, 0.0115) == lock.ACCEPT and lock.source == b"arm"
    assert lock.classify(b"grip", False, 0.004) == lock.IGNORE
    # the locked source without the joints is still the locked source (the loop rejects it)
    assert lock.classify(b"arm", False, 0.005) == lock.ACCEPT
    # a sender not in the graph yet is waited for before any lock
    fresh = SourceLock(silence=0.01)
    fresh.set_publishers({b"arm": "/plant_sim"})
    assert fresh.classify(b"new", True, 0.0) == fresh.LISTEN
    assert fresh.classify(b"new", True, 0.02) == fresh.WAIT and not fresh.locked
    # a sender the graph does not show yet, heard while listening: refused
    lag = SourceLock(silence=0.01)
    lag.set_publishers({b"arm": "/plant_sim"})
    assert lag.classify(b"arm", True, 0.0) == lag.LISTEN
    assert lag.classify(b"ghost", True, 0.005) == lag.LISTEN
    assert lag.classify(b"arm", True, 0.011) == lag.AMBIGUOUS and not lag.locked
    # a second source of the joints while locked is a fault, until the locked one is silent
    lock.set_publishers({b"arm": "/plant_sim", b"sim": "/stale_sim"})
    assert lock.classify(b"sim", True, 0.0214) == lock.FOREIGN  # silent 9.9 ms < 10 ms
    assert "/stale_sim" in lock.message and "/plant_sim" in lock.message
    assert lock.classify(b"sim", True, 0.0216) == lock.ACCEPT and lock.moves == 1
    assert lock.classify(b"arm", True, 0.022) == lock.FOREIGN
    # silent, but two senders heard since: no move
    two = SourceLock(silence=0.01)
    two.set_publishers({b"a": "/a"})
    assert two.classify(b"a", True, -0.02) == two.LISTEN
    assert two.classify(b"a", True, 0.0) == two.ACCEPT
    two.set_publishers({b"a": "/a", b"b": "/b", b"c": "/c"})
    assert two.classify(b"b", True, 0.005) == two.FOREIGN
    assert two.classify(b"c", True, 0.006) == two.FOREIGN
    assert two.classify(b"b", True, 0.0105) == two.FOREIGN and two.source == b"a"
    lock.reset()
    lock.set_publishers({b"arm": "/plant_sim"})
    assert lock.classify(b"arm", True, 1.0) == lock.LISTEN
    assert lock.classify(b"arm", True, 1.02) == lock.ACCEPT and lock.source == b"arm"
    # a second publisher matched but not in the graph yet (nor heard): no lock until it is
    late = SourceLock(silence=0.01)
    late.set_publishers({b"sim": "/stale_sim"})
    late.matched = 2
    assert late.classify(b"sim", True, 0.0) == late.LISTEN
    assert late.classify(b"sim", True, 0.02) == late.WAIT and not late.locked
    assert "2 publishers of /joint_states matched, the graph shows 1" in late.message
    late.set_publishers({b"sim": "/stale_sim", b"arm": "/plant_sim"})
    assert late.classify(b"sim", True, 0.021) == late.AMBIGUOUS and not late.locked
    # the listening runs on the wall clock: simulated time may stand still meanwhile
    sim = SourceLock(silence=0.5)
    sim.set_publishers({b"arm": "/plant_sim"})
    assert sim.classify(b"arm", True, 0.0, wall=100.0) == sim.LISTEN
    assert sim.classify(b"arm", True, 0.0, wall=100.6) == sim.ACCEPT


def test_source_lock_named_node_only():
    """measurement.source_node: the lock goes to that node's publisher only, never elsewhere;
    another node's joints are ignored; a restarted driver (a new publisher of the same node)
    takes the lock after the old one fell silent."""
    from flexlink_control.core.guards.sourcelock import SourceLock

    lock = SourceLock(silence=0.01, source_node="plant_sim")
    lock.set_publishers({b"sim": "/stale_sim", b"arm": "/plant_sim"})
    assert lock.classify(b"sim", True, 0.000) == lock.OTHER_NODE and not lock.locked
    assert "/stale_sim" in lock.message and "plant_sim" in lock.message
    assert lock.classify(b"arm", True, 0.001) == lock.ACCEPT and lock.source == b"arm"
    assert lock.classify(b"sim", True, 0.002) == lock.OTHER_NODE
    assert lock.classify(b"sim", True, 1.000) == lock.OTHER_NODE and lock.source == b"arm"
    lock.set_publishers({b"sim": "/stale_sim", b"arm": "/plant_sim", b"arm2": "/plant_sim"})
    assert lock.classify(b"arm2", True, 0.003) == lock.FOREIGN  # the old one still speaks
    assert lock.classify(b"arm2", True, 1.5) == lock.ACCEPT and lock.source == b"arm2"
    # a namespace-qualified name matches that namespace only
    ns = SourceLock(silence=0.01, source_node="/robot1/joint_state_broadcaster")
    ns.set_publishers(
        {b"a": "/robot2/joint_state_broadcaster", b"b": "/robot1/joint_state_broadcaster"}
    )
    assert ns.classify(b"a", True, 0.0) == ns.OTHER_NODE
    assert ns.classify(b"b", True, 0.0) == ns.ACCEPT


def test_foreign_source_counted_and_reported_as_error(loop):
    loop.refuse_foreign(1.0, "publisher ab sends hub/tip")
    assert loop.count.rejected["foreign_source"] == 1
    level, msg = loop.status(1.5)
    assert level == 2 and "measurement conflict: publisher ab" in msg
    assert loop.status(2.1)[0] != 2  # a second after the last conflict


def test_the_diagnostics_are_every_counter():
    """/diagnostics lists the counters from their fields (issue 36: 13 hand-written lines that a
    new counter could miss): every field once, the rejections per reason, the queue's withheld
    answers under the key the docs name."""
    from dataclasses import fields

    from flexlink_control.core.guards.safety import REJECT_REASONS, Counters

    c = Counters(steps=7, withheld=3, max_effort_mismatch=0.012345)
    c.rejected["missing_joint"] = 2
    items = dict(c.items())
    names = {f.name for f in fields(Counters)} - {"rejected", "withheld"}
    assert names <= set(items) and items["steps"] == "7"
    assert items["withheld_stale_answers"] == "3" and "withheld" not in items
    assert items["max_effort_mismatch"] == "0.01235"
    assert {f"rejected_{r}" for r in REJECT_REASONS} <= set(items)
    assert items["rejected_missing_joint"] == "2"
    assert len(items) == len(c.items())  # no key twice
