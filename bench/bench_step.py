#!/usr/bin/env python3
"""Microseconds per FO-SMC update: the package's step against a straightforward numpy
implementation.

Both run in the same process on the same measurement sequence (a closed-loop
regulation run); the per-call time is measured with perf_counter around each call.
"""

from __future__ import annotations

import numpy as np

from common import regulation_run, save, stats_us, step_times, timed


class NaiveFOSMC:
    """The paper's final law, written the obvious way with numpy (the baseline)."""

    def __init__(self, d, u_max=0.5):
        o, S = d.observer, d.surface
        self.N, self.L, self.H, self.G, self.D = o.N, o.L, o.H[:, 0], o.G, o.D
        self.Gamma, self.k1, self.k2, self.GB = S.Gamma[0], S.k1, S.k2, d.GB
        self.nx, self.nq = d.design_model.nstates, d.nq
        self.eta = d.x0_map() @ np.zeros(2)
        self.u_max = u_max

    def step(self, yc, yt, th, dth=0.0, ddth=0.0):
        y = np.array([yc, yt])
        g = self.G @ y + self.D @ self.eta
        xd = np.zeros(self.nx)
        xd[0], xd[self.nq] = th, dth
        dxd = np.zeros(self.nx)
        dxd[0], dxd[self.nq] = dth, ddth
        sigma = g[1] - self.Gamma @ xd
        u = (
            g[0]
            - self.k2 / self.GB * np.sign(sigma)
            + (self.Gamma @ dxd + self.k1 * (self.Gamma @ xd)) / self.GB
        )
        ua = float(np.clip(u, -self.u_max, self.u_max))
        self.eta = self.N @ self.eta + self.L @ y + self.H * ua
        return ua


def main(n=20000):
    d, ctrl, ys = regulation_run(n)
    fast = step_times(ctrl, ys)
    base = step_times(NaiveFOSMC(d), ys)
    # overhead of the timing harness itself
    it = iter(ys)
    empty = timed(lambda: next(it), n)
    res = {
        "package_step": stats_us(fast),
        "naive_numpy_step": stats_us(base),
        "harness_overhead": stats_us(empty),
    }
    res["speedup_median"] = res["naive_numpy_step"]["median_us"] / res["package_step"]["median_us"]
    res["target_median_us"] = 5.0
    save("step", res)
    print(
        f"FO-SMC step: {res['package_step']['median_us']:.2f} us median, "
        f"{res['package_step']['p99_us']:.2f} us p99 "
        f"(naive numpy: {res['naive_numpy_step']['median_us']:.2f} / "
        f"{res['naive_numpy_step']['p99_us']:.2f} us; "
        f"harness {res['harness_overhead']['median_us']:.2f} us) -> {res['speedup_median']:.1f}x"
    )
    return res


if __name__ == "__main__":
    main()
