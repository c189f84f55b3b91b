"""The loop's watch (core, no ROS): a torque at its limit for long, a limit cycle."""

from __future__ import annotations

import math

from flexlink_control.core.guards.loopwatch import LoopWatch

DT = 1e-3


def _run(w: LoopWatch, errs, us) -> list[tuple[int, str]]:
    out = []
    for k, (e, u) in enumerate(zip(errs, us, strict=True)):
        m = w.step(e, u)
        if m:
            out.append((k, m))
    return out


def test_a_settled_loop_says_nothing():
    w = LoopWatch(DT, 0.5)
    t = [k * DT for k in range(5000)]
    errs = [0.3 * math.exp(-3 * x) * math.cos(20 * x) for x in t]  # a decaying step response
    us = [0.5 if x < 0.2 else 0.1 * math.exp(-3 * x) for x in t]  # 0.2 s at the limit
    assert _run(w, errs, us) == [] and w.settled_at is not None and not w.active


def test_a_limit_cycle_after_settling_is_said_once_with_its_size_and_frequency():
    """Issue 37: the loop held within 0.3 mrad until 4.0 s, then swung by +-73 mrad at full
    torque: said once, with the amplitude and the frequency; over when it settles again."""
    w = LoopWatch(DT, 0.5)
    n1, n2 = 4000, 3000
    errs = [2e-4] * n1 + [0.073 * math.sin(2 * math.pi * 1.5 * k * DT) for k in range(n2)]
    us = [0.01] * n1 + [0.5 if e > 0 else -0.5 for e in errs[n1:]]
    said = _run(w, errs, us)
    cycles = [m for _, m in said if "oscillating" in m]
    assert len(cycles) == 1, said
    assert "+-73 mrad at 1.5 Hz after having settled at t = 0.50 s" in cycles[0], cycles[0]
    k = next(k for k, m in said if "oscillating" in m)
    assert n1 < k < n1 + 1500  # within four half-cycles (1.33 s) of its start
    assert "limit_cycle" in w.active
    _run(w, [0.0] * 600, [0.0] * 600)
    assert "limit_cycle" not in w.active


def test_a_limit_cycle_before_any_settling_is_not_one():
    """A loop that never settled oscillates as a step response does: not a limit cycle."""
    w = LoopWatch(DT, 0.5)
    errs = [0.01 * math.sin(2 * math.pi * 2 * k * DT) for k in range(4000)]
    assert _run(w, errs, [0.0] * 4000) == [] and w.settled_at is None


def test_long_saturation_is_said_once_per_run_at_the_limit():
    w = LoopWatch(DT, 0.5, sat_time=1.0)
    said = _run(w, [0.5] * 2500, [0.5] * 1200 + [0.2] * 100 + [-0.5] * 1200)
    assert [k for k, _ in said] == [999, 2299], said
    assert all("at u_max for 1 s" in m for _, m in said)
    w.reset()
    assert w.active == {} and w.settled_at is None
