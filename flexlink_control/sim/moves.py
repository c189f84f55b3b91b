"""Moves judged from their samples: where each move of a reference starts and ends, when the tip
settled at its goal, its overshoot. Used by ``flexlink report`` (a run of several goals is judged
per move) and ``flexlink goal`` (each goal's move as it happens).
"""

from __future__ import annotations

import math

import numpy as np

from flexlink_control.sim.simulate import settling_time

__all__ = ["judge_move", "split_moves"]

#: a reference that changes by more than this between samples is moving [rad]
STILL = 1e-12


def judge_move(t, tip, ref, goal: float, start: float, tolerance: float, hold: float) -> dict:
    """A move's times from its samples (pure: the tests call it on arrays).

    Parameters
    ----------
    t, tip, ref : sequence of float
        The stamps [s], the measured tip [rad] and the reference tip angle [rad] of the samples
        since the goal was sent (the same stamps: fo_smc's signals are stamped with the
        measurements').
    goal, start : float
        The goal and the angle the move starts from [rad].
    tolerance, hold : float
        Settled: within ``tolerance`` [rad] of the goal for ``hold`` [s] after the reference
        reached it.

    Returns
    -------
    dict
        ``started_at``, ``reference_done_at``, ``settled_at`` (the first time from which the
        tip stays within ``tolerance`` of the goal to the end, as
        :func:`~flexlink_control.sim.simulate.settling_time`; None until each is seen) and
        ``overshoot_rad`` (beyond the goal in the move's direction, 0 if none).
    """
    out = {"started_at": None, "reference_done_at": None, "settled_at": None, "overshoot_rad": 0.0}
    t, tip, ref = (np.asarray(a, dtype=float) for a in (t, tip, ref))
    moved = np.nonzero(np.abs(ref - start) > STILL)[0]
    if not moved.size:
        return out
    i0 = max(int(moved[0]) - 1, 0)
    out["started_at"] = float(t[i0])
    done = np.nonzero(np.abs(ref[i0:] - goal) <= STILL)[0]
    sign = 1.0 if goal >= start else -1.0
    out["overshoot_rad"] = max(0.0, float(np.max(sign * (tip[i0:] - goal))))
    if not done.size:
        return out
    out["reference_done_at"] = float(t[i0 + done[0]])
    ts = settling_time(t[i0:], tip[i0:] - goal, tolerance, hold)
    if math.isfinite(ts) and t[-1] - max(ts, out["reference_done_at"]) >= hold - 1e-12:
        out["settled_at"] = ts
    return out


def split_moves(t, tip, ref, tolerance: float = 1e-3, hold: float = 0.5) -> list[dict]:
    """The moves of a run: each stretch where the reference moves, up to the next one (a run
    whose reference never moves is one move, to that reference, from the run's start).

    Parameters
    ----------
    t, tip, ref : sequence of float
        The stamps [s], the judged tip angle and the reference tip angle [rad].
    tolerance, hold : float
        A move has settled when the tip stays within ``tolerance`` [rad] of its goal for
        ``hold`` [s] (before the next move starts, or the run ends).

    Returns
    -------
    list of dict
        Per move: ``start_rad``, ``goal_rad``, ``started_at``, ``reference_done_at``,
        ``settled_at``, ``settling_time_s`` (from the start; None: not settled before the next
        move or the end),
        ``planned_s`` (the reference's length), ``overshoot_rad``, ``final_error_rad``.
    """
    t, tip, ref = (np.asarray(a, dtype=float) for a in (t, tip, ref))
    if t.size < 2:
        return []
    moving = np.abs(np.diff(ref)) > STILL
    # a move: from the sample before the first change of a stretch of changes to the next stretch
    starts = [0] if not moving.any() else []
    for k in np.nonzero(moving)[0]:
        if not starts or (k > 0 and not moving[k - 1]):
            starts.append(int(k))
    out = []
    for n, i0 in enumerate(starts):
        i1 = starts[n + 1] + 1 if n + 1 < len(starts) else t.size
        seg_t, seg_tip, seg_ref = t[i0:i1], tip[i0:i1], ref[i0:i1]
        later = np.nonzero(np.abs(np.diff(seg_ref)) > STILL)[0]
        done = int(later[-1]) + 1 if later.size else 0
        goal, start = float(seg_ref[done]), float(seg_ref[0])
        if later.size:
            j = judge_move(seg_t, seg_tip, seg_ref, goal, start, tolerance, hold)
        else:  # a reference that never moves: regulation to it from the start
            start = float(seg_tip[0])
            ts = settling_time(seg_t, seg_tip - goal, tolerance, hold)
            sign = 1.0 if goal >= start else -1.0
            j = {
                "started_at": float(seg_t[0]),
                "reference_done_at": float(seg_t[0]),
                "settled_at": ts if math.isfinite(ts) else None,
                "overshoot_rad": max(0.0, float(np.max(sign * (seg_tip - goal)))),
            }
        settled = j["settled_at"]
        out.append(
            {
                "start_rad": start,
                "goal_rad": goal,
                "started_at": j["started_at"],
                "reference_done_at": j["reference_done_at"],
                "settled_at": settled,
                "settling_time_s": None if settled is None else settled - j["started_at"],
                "planned_s": (
                    None
                    if j["reference_done_at"] is None
                    else j["reference_done_at"] - j["started_at"]
                ),
                "overshoot_rad": j["overshoot_rad"],
                "final_error_rad": float(seg_tip[-1] - goal),
            }
        )
    return out
