"""Moves judged from their samples (sim/moves.py): flexlink report per move, flexlink goal."""

from __future__ import annotations

import math

import numpy as np
import pytest

from flexlink_control.sim.moves import judge_move, split_moves


def _move(overshoot=0.0, settle_extra=0.2, n=3000, dt=1e-3):
    """A synthetic move 0.2 -> 0.5 rad: the reference a ramp from 0.1 s to 0.9 s, the tip the
    reference plus a decaying overshoot that is within 1 mrad ``settle_extra`` after it ends."""
    t = np.arange(n) * dt
    ref = np.clip(0.2 + (t - 0.1) / 0.8 * 0.3, 0.2, 0.5)
    ref[t >= 0.9] = 0.5
    tip = ref.copy()
    after = t >= 0.9
    decay = np.exp(-(t[after] - 0.9) / (settle_extra / math.log(max(overshoot, 1e-9) / 1e-3)))
    tip[after] += overshoot * decay if overshoot > 1e-3 else 0.0
    return t, tip, ref


def test_judge_move_counts_from_the_move_start_to_the_last_sample_outside():
    t, tip, ref = _move(overshoot=5e-3, settle_extra=0.2)
    j = judge_move(t, tip, ref, 0.5, 0.2, 1e-3, 0.5)
    assert j["started_at"] == pytest.approx(0.1, abs=1.5e-3)
    assert j["reference_done_at"] == pytest.approx(0.9, abs=1.5e-3)
    assert j["settled_at"] == pytest.approx(1.1, abs=2e-3)  # 0.2 s after the reference's end
    assert j["overshoot_rad"] == pytest.approx(5e-3, rel=1e-3)


def test_judge_move_waits_for_the_hold_and_sees_a_move_down():
    t, tip, ref = _move(overshoot=5e-3, settle_extra=0.2, n=1400)  # 0.3 s after settling
    assert judge_move(t, tip, ref, 0.5, 0.2, 1e-3, 0.5)["settled_at"] is None
    assert judge_move(t, tip, ref, 0.5, 0.2, 1e-3, 0.25)["settled_at"] is not None
    # mirrored: a move down, the overshoot below the goal
    j = judge_move(t, 0.7 - tip, 0.7 - ref, 0.2, 0.5, 1e-3, 0.25)
    assert j["overshoot_rad"] == pytest.approx(5e-3, rel=1e-3)
    # nothing moved yet
    flat = np.full_like(t, 0.2)
    assert judge_move(t, flat, flat, 0.5, 0.2, 1e-3, 0.5)["started_at"] is None


def test_split_moves_judges_each_move_of_a_run_of_goals():
    """Two moves (0.2 -> 0.5, then 0.5 -> 0.2 from t = 1.5 s): each settles 0.2 s after its
    reference ends and is judged against its own goal (one max overshoot over the whole run
    judged the second move by the first's)."""
    t, tip, ref = _move(overshoot=5e-3, settle_extra=0.2, n=1500)
    t2, tip2, ref2 = _move(overshoot=3e-3, settle_extra=0.2, n=2000)
    tip2, ref2 = 0.7 - tip2, 0.7 - ref2  # mirrored: 0.5 -> 0.2
    T = np.concatenate([t, 1.5 + t2])
    moves = split_moves(T, np.concatenate([tip, tip2]), np.concatenate([ref, ref2]), 1e-3, 0.25)
    assert [round(m["goal_rad"], 9) for m in moves] == [0.5, 0.2]
    assert [round(m["start_rad"], 9) for m in moves] == [0.2, 0.5]
    for m, over in zip(moves, (5e-3, 3e-3), strict=True):
        assert m["planned_s"] == pytest.approx(0.8, abs=2e-3)
        assert m["settling_time_s"] == pytest.approx(1.0, abs=3e-3)
        assert m["overshoot_rad"] == pytest.approx(over, rel=1e-3)


def test_split_moves_of_a_regulation_is_one_move_from_the_start():
    t = np.arange(3000) * 1e-3
    tip = 0.785 - 0.4 * np.exp(-t / 0.2)
    (m,) = split_moves(t, tip, np.full_like(t, 0.785), 1e-3, 0.5)
    assert m["started_at"] == 0.0 and m["goal_rad"] == 0.785
    assert m["settling_time_s"] == pytest.approx(0.2 * math.log(0.4 / 1e-3), abs=2e-3)
