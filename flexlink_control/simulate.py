"""Offline closed loop: the same controller and plant objects the ROS nodes use.

One sample ``k`` does exactly what the lockstep ROS loop does:
measure ``y_k``, compute ``u_k`` with the reference at ``t_k``, apply it over
``[t_k, t_k + h)``.  Results are columns of a :class:`Trajectory`.
"""
from __future__ import annotations

from dataclasses import dataclass
import math
from typing import Callable

import numpy as np

from .controller import FOSMC
from .reference import Reference

__all__ = ["Trajectory", "run_closed_loop", "metrics", "TRAJECTORY_COLUMNS"]

TRAJECTORY_COLUMNS = ("t", "theta", "theta_c", "theta_t", "theta_d", "sigma", "u")


@dataclass
class Trajectory:
    t: np.ndarray
    theta: np.ndarray
    theta_c: np.ndarray  # as measured (noise included)
    theta_t: np.ndarray
    theta_d: np.ndarray
    sigma: np.ndarray
    u: np.ndarray  # torque applied [N m]
    u_raw: np.ndarray  # torque before saturation
    tip_true: np.ndarray  # noise-free tip angle

    def as_columns(self) -> dict[str, np.ndarray]:
        return {c: getattr(self, c) for c in TRAJECTORY_COLUMNS}

    def write_csv(self, path) -> None:
        cols = self.as_columns()
        data = np.column_stack([cols[c] for c in TRAJECTORY_COLUMNS])
        np.savetxt(path, data, delimiter=",", header=",".join(TRAJECTORY_COLUMNS), comments="", fmt="%.12g")


def run_closed_loop(
    controller: FOSMC,
    plant,
    reference: Reference,
    duration: float,
    *,
    progress: Callable[[float], None] | None = None,
) -> Trajectory:
    """Simulate ``duration`` seconds; returns the trajectory sampled at the control rate."""
    dt = plant.dt
    n = int(round(duration / dt)) + 1
    out = {k: np.empty(n) for k in ("t", "theta", "theta_c", "theta_t", "theta_d", "sigma", "u", "u_raw", "tip_true")}
    controller.reset()
    step = controller.step
    c1 = plant.ss.C[1]
    for k in range(n):
        t = k * dt
        yc, yt = plant.measure()
        th_d, dth_d, ddth_d = reference(t)
        r = step(yc, yt, th_d, dth_d, ddth_d)
        out["t"][k] = t
        out["theta"][k] = plant.x[0]
        out["theta_c"][k] = yc
        out["theta_t"][k] = yt
        out["tip_true"][k] = c1 @ plant.x
        out["theta_d"][k] = th_d
        out["sigma"][k] = r.sigma
        out["u_raw"][k] = r.u
        out["u"][k] = plant.step(r.u_applied)
        if progress is not None and k % 1000 == 0:
            progress(t)
    return Trajectory(**out)


def settling_time(t: np.ndarray, err: np.ndarray, tol: float) -> float:
    """First time after which |err| stays below tol (inf if it never does)."""
    bad = np.flatnonzero(~(np.abs(err) < tol))
    if bad.size == 0:
        return float(t[0])
    if bad[-1] == t.size - 1:
        return math.inf
    return float(t[bad[-1] + 1])


def metrics(tr: Trajectory, *, use_true_tip: bool = True) -> dict:
    """The metrics of ``flexlink simulate`` (SI units)."""
    tip = tr.tip_true if use_true_tip else tr.theta_t
    err = tip - tr.theta_d
    finite = bool(np.all(np.isfinite(tip)) and np.all(np.isfinite(tr.u)))
    final_d = tr.theta_d[-1]
    d0 = tr.theta_d[0]
    # Overshoot beyond the final reference, in the direction of motion.
    direction = math.copysign(1.0, final_d - tip[0]) if final_d != tip[0] else 1.0
    over = float(np.max(direction * (tip - final_d))) if tip.size else 0.0
    return {
        "settling_time_1mrad": settling_time(tr.t, err, 1e-3),
        "peak_torque": float(np.max(np.abs(tr.u))),
        "final_tip_error": float(err[-1]),
        "rms_tip_error": float(np.sqrt(np.mean(err**2))),
        "max_overshoot": max(0.0, over),
        "finite": finite,
        "duration": float(tr.t[-1]),
        "samples": int(tr.t.size),
    }
