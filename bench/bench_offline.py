#!/usr/bin/env python3
"""Offline closed loop, 10 s at 1 kHz, 5-mode plant, as a ratio to real time.

Three implementations of the same closed loop (shipped configs, regulation):
the fused loop (``run_closed_loop_fast``), the object loop the nodes run
(``run_closed_loop``), and the baseline: scipy.integrate.solve_ivp (RK45,
rtol 1e-9, atol 1e-12) integrating the plant's ODE over each sample with the
torque held, the same controller object stepping between samples.
"""

from __future__ import annotations

import time

import numpy as np
from scipy.integrate import solve_ivp

from flexlink_control.sim.simulate import run_closed_loop, run_closed_loop_fast

from common import save, shipped

DURATION = 10.0


def baseline_solve_ivp(duration):
    d, ctrl, plant, ref = shipped()
    A, B, C = plant.ss.A, plant.ss.B[:, 0], plant.ss.C
    x = plant.x.copy()
    dt = plant.dt
    n = int(round(duration / dt)) + 1
    tip = np.empty(n)
    ctrl.reset()
    for k in range(n):
        y = C @ x
        r = ctrl.step(y[0], y[1], *ref(k * dt))
        u = max(-0.5, min(0.5, r.u_applied))
        tip[k] = y[1]
        sol = solve_ivp(lambda t, z, u=u: A @ z + B * u, (0.0, dt), x, rtol=1e-9, atol=1e-12)
        x = sol.y[:, -1]
    return tip


def timeit(fn, repeat=3):
    best = np.inf
    out = None
    for _ in range(repeat):
        t0 = time.perf_counter()
        out = fn()
        best = min(best, time.perf_counter() - t0)
    return best, out


def main():
    def fast():
        d, c, p, r = shipped()
        return run_closed_loop_fast(c, p, r, DURATION)

    def exact():
        d, c, p, r = shipped()
        return run_closed_loop(c, p, r, DURATION)

    t_fast, tr_fast = timeit(fast, repeat=5)
    t_exact, tr_exact = timeit(exact, repeat=5)
    t_base, tip_base = timeit(lambda: baseline_solve_ivp(DURATION), repeat=1)
    res = {
        "duration_s": DURATION,
        "fast_wall_s": t_fast,
        "fast_x_realtime": DURATION / t_fast,
        "object_loop_wall_s": t_exact,
        "object_loop_x_realtime": DURATION / t_exact,
        "solve_ivp_wall_s": t_base,
        "solve_ivp_x_realtime": DURATION / t_base,
        "fast_vs_solve_ivp": t_base / t_fast,
        "max_tip_diff_fast_vs_solve_ivp": float(np.max(np.abs(tr_fast.tip_true - tip_base))),
        "max_tip_diff_fast_vs_object": float(np.max(np.abs(tr_fast.tip_true - tr_exact.tip_true))),
        "target_x_realtime": 200.0,
    }
    save("offline", res)
    print(
        f"offline 10 s: fused {res['fast_x_realtime']:.0f}x real time, object loop "
        f"{res['object_loop_x_realtime']:.0f}x, "
        f"solve_ivp baseline {res['solve_ivp_x_realtime']:.2f}x ({res['fast_vs_solve_ivp']:.0f}x "
        "slower than fused); "
        f"max tip difference vs solve_ivp {res['max_tip_diff_fast_vs_solve_ivp']:.1e} rad"
    )
    return res


if __name__ == "__main__":
    main()
