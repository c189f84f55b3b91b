"""The loop's hold (core, no ROS): late and withheld answers over a sliding window."""

from __future__ import annotations

import pytest

from flexlink_control.core.guards.holding import CommandLog, HoldGuard, allowed_periods

MS = 1_000_000  # ns


def test_on_time_answers_are_held():
    g = HoldGuard(100, 1e-3, limit=0.5, warn=0.1)
    for _ in range(300):
        g.record(400_000, withheld=False)  # 0.4 ms after the stamp: within the period
    assert g.full and g.bad == 0 and g.verdict() is None


def test_a_fixed_stamp_offset_is_not_lateness():
    """A driver whose stamps run 50 ms behind this clock: the offset is the baseline."""
    g = HoldGuard(100, 1e-3)
    for k in range(300):
        g.record(50 * MS + (k % 3) * 100_000, withheld=False)
    assert g.bad == 0 and g.verdict() is None


def test_late_answers_warn_then_stop():
    g = HoldGuard(100, 1e-3, limit=0.5, warn=0.1)
    for _ in range(100):
        g.record(300_000, withheld=False)
    for _ in range(20):  # 20 of the last 100 answered 2.3 ms after their stamp
        g.record(2_300_000 + 300_000, withheld=False)
    assert g.bad == 20 and g.verdict() == "warn"
    for _ in range(40):
        g.record(None, withheld=True)  # withheld after a stall
    # the first of the run leaves the driver a command one period old, as an answer a period
    # beyond the one in time does (allowed): 39 of the 40 count
    assert g.bad == 59 and g.bad_withheld == 39 and g.verdict() == "stop"
    assert g.withheld_total == 40 and g.late_total == 20


def test_a_design_stable_later_allows_later_answers():
    """Answers 1.5 ms beyond the one in time (they may act three periods late): late for a
    guard allowing one period, not for one allowing two (a design stable with the command three
    periods late: allowed_periods(3) = 2); 2.5 ms beyond are late for both."""
    one, two = HoldGuard(100, 1e-3), HoldGuard(100, 1e-3, periods=allowed_periods(3))
    for g in (one, two):
        for _ in range(100):
            g.record(300_000, withheld=False)
        for _ in range(30):
            g.record(300_000 + 1_500_000, withheld=False)
    assert one.bad == 30 and two.bad == 0
    for g in (one, two):
        for _ in range(30):
            g.record(300_000 + 2_500_000, withheld=False)
    assert one.bad == 60 and two.bad == 30
    # withheld in a row: the first one (one allowed period) or two (two) are not counted
    for g in (one, two):
        g.reset()
        for _ in range(10):
            g.record(None, withheld=True)
        g.record(300_000, withheld=False)
    assert (one.bad, two.bad, one.withheld_total) == (9, 8, 10)
    # a backlog's sign stays a period: late() asks one period whatever is allowed
    assert two.late(300_000 + 1_500_000) and not two.late(300_000 + 900_000)
    two.reset()
    assert two.periods == 2
    # given the design's late periods, the guard derives its allowance and keeps them (a reset
    # too): the stop's words name what the design is verified for
    three = HoldGuard(100, 1e-3, late_periods=3)
    three.reset()
    assert (three.periods, three.late_periods) == (2, 3)
    assert (HoldGuard(100, 1e-3).periods, HoldGuard(100, 1e-3).late_periods) == (1, 1)
    assert not HoldGuard(100, 1e-3).late(10**9)  # nothing seen: nothing late
    # the allowance: one period less than the design is stable with, one at least
    assert [allowed_periods(n) for n in (0, 1, 2, 3, 4)] == [1, 1, 1, 2, 3]
    with pytest.raises(ValueError, match="at least 1"):
        HoldGuard(100, 1e-3, periods=0)


def test_the_window_slides():
    g = HoldGuard(50, 1e-3, limit=0.5)
    for _ in range(50):
        g.record(None, withheld=True)
    assert g.verdict() == "stop"
    for _ in range(50):
        g.record(200_000, withheld=False)
    assert g.bad == 0 and g.verdict() is None


def test_no_verdict_before_the_window_is_full():
    g = HoldGuard(100, 1e-3)
    for _ in range(99):
        g.record(None, withheld=True)
    assert g.verdict() is None
    g.record(None, withheld=True)
    assert g.verdict() == "stop"


def test_bad_window_refused():
    with pytest.raises(ValueError, match="at least 1 sample"):
        HoldGuard(0, 1e-3)


def test_a_drivers_backlog_after_a_gap_is_not_counted():
    """The watchdog saw a gap; the driver then sends the measurements it held back in a burst
    (a stalled driver that catches up): their withheld answers are not the loop's, up to the
    first answer; after it, withheld answers count again."""
    g = HoldGuard(100, 1e-3, limit=0.5)
    for _ in range(100):
        g.record(300_000, withheld=False)
    g.reset(after_gap=True)
    for _ in range(140):
        g.record(None, withheld=True)
    assert g.bad == 0 and g.seen == 0 and g.backlog_total == 140
    g.record(300_000, withheld=False)
    for _ in range(60):
        g.record(None, withheld=True)
    for _ in range(39):
        g.record(300_000, withheld=False)
    assert g.full and g.bad == 59 and g.verdict() == "stop"  # (the run's first allowed)
    # a reset that is not after a gap counts the withheld answers (beyond the first of a run)
    g.reset()
    g.record(None, withheld=True)
    g.record(None, withheld=True)
    assert g.bad == 1


def test_a_new_locks_backlog_is_not_judged_during_the_grace():
    """At a new lock what queued while the lock waited reaches the loop over several takes:
    samples recorded within a window's time of ``grace_from``, late or withheld, are not
    judged; later ones are."""
    g = HoldGuard(100, 1e-3, limit=0.5)
    g.reset(grace_from=9.9)  # 100 samples of 1 ms: not judged before 10.0 s
    for k in range(300):
        # three takes of a backlog, each newest answered with a smaller age, within 6 ms
        answered = k % 100 == 99
        g.record(90_000_000 - k * 300_000 if answered else None, not answered, 9.99 + k * 2e-5)
    assert g.seen == 0 and g.bad == 0 and g.backlog_total == 297
    for k in range(100):
        g.record(None, withheld=True, mono=10.0 + k * 1e-3)
    assert g.full and g.verdict() == "stop"


def test_the_latency_is_learnt_during_the_grace():
    """A grace does not judge, but its answers still tell the transport's latency: a backlog
    right after it (a stall) is seen as late, so the loop answers only its newest. Without this
    fo_smc answered all 30 of a stall's backlog once in CI, its stall falling just after the
    grace of its first lock (test_stall_answers_only_the_newest)."""
    g = HoldGuard(250, 1e-3)
    g.reset(grace_from=0.0)  # 0.25 s not judged
    for k in range(200):  # 200 answers within the grace, 0.3 ms old each
        g.record(300_000, withheld=False, mono=k * 1e-3)
    assert g.seen == 0  # none judged
    assert not g.late(300_000 + 900_000)
    assert g.late(300_000 + 30_000_000)  # a message 30 ms older than the latency: late


MS = 1_000_000  # ns


def test_command_log_says_which_command_acted_over_each_period():
    """A stop's commands and their send times (latency 0.3 ms: an answer in time is sent
    0.3 ms after its tick). An answer in time acts from the next tick; after a stall the
    driver held the last command it had, then the watchdog's safe torque from the first tick
    more than half a period after its phase; what acts before a late answer's command does is
    the rest of the log."""
    log = CommandLog(-0.5, latency_ns=300_000, dt_ns=MS)
    log.sent(100 * MS + 300_000, -0.4)  # the answer to tick 100, in time
    log.sent(101 * MS + 300_000, -0.3)  # ... to tick 101
    log.sent(112 * MS + 950_000, 0.0)  # the watchdog's trip, late in period 112
    assert log.acting(100 * MS) == -0.5  # the law's last: before the stop's first answer
    assert log.acting(101 * MS) == -0.4
    assert log.acting(102 * MS) == -0.3  # held through the stall ...
    assert log.acting(113 * MS) == -0.3  # (the trip came 0.65 ms after the answers' phase)
    assert log.acting(114 * MS) == 0.0  # ... then the safe torque
    # the backlog's newest, tick 130, answered at 4.3 ms after it: its command acts from 135
    assert log.ahead(130 * MS, 134 * MS + 300_000) == [0.0] * 4
    assert log.ahead(131 * MS, 131 * MS + 310_000) == []  # in time: from the next tick


def test_command_log_takes_a_silent_driver_to_have_held_its_command_through_a_gap():
    """The watchdog trips in a gap of the measurements (a stalled driver, a blackout of the
    middleware: both ways): the command the driver had before the gap acts through it, and the
    commands sent since the trip (the watchdog's safe torque) act only from its end, when the
    measurements are back. Before, the safe torque counted from its send time: through a
    relaying driver plant_sim held the brake's +0.01 N m for 320 ticks that the model took as
    0, and the arm was left turning at 20 mrad/s."""
    log = CommandLog(-0.5, latency_ns=300_000, dt_ns=MS)
    log.sent(100 * MS + 300_000, 0.01)  # the brake's answer to tick 100, in time
    log.sent(111 * MS + 100_000, 0.0)  # the watchdog's trip
    log.sent(116 * MS + 100_000, 0.0)  # ... its safe torque again
    log.resumed(111 * MS + 100_000, 430 * MS + 500_000)  # back at 430.5 ms
    assert log.acting(101 * MS) == 0.01
    assert log.acting(200 * MS) == 0.01  # held through the gap
    assert log.acting(430 * MS) == 0.01
    assert log.acting(431 * MS) == 0.0  # the newest, from the first tick after the return
    log.resumed(500 * MS, 501 * MS)  # nothing sent since: nothing moves
    assert log.acting(600 * MS) == 0.0


def test_command_log_sends_a_late_answer_only_at_the_phase_of_one_in_time():
    """Sent near the tick, a command may act from that tick or the next: a late answer is sent
    only within a quarter period of an answer in time's phase, unless nothing was sent for
    five periods."""
    log = CommandLog(0.0, latency_ns=300_000, dt_ns=MS)
    log.sent(10 * MS + 300_000, 0.1)
    assert log.in_phase(11 * MS, 11 * MS + 300_000)  # in time
    assert log.in_phase(5 * MS, 11 * MS + 500_000)  # late by whole periods, at the phase
    assert not log.in_phase(5 * MS, 11 * MS + 900_000)  # near the next tick
    assert not log.in_phase(5 * MS, 12 * MS + 10_000)
    assert log.in_phase(5 * MS, 16 * MS + 900_000)  # 6.6 periods without a command: send
