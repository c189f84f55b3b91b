#!/usr/bin/env python3
"""~/beam on and off: does publishing the markers (and reading the reference for them) cost the
1 kHz loop? plant_sim (realtime) against fo_smc, alternating markers off / on, --repeats times
each, --duration seconds per run; the late-command fraction of each run, and the spread of the
off runs as the yardstick (issue 14: on must stay within the run-to-run spread of off)."""

from __future__ import annotations

import argparse
import sys

import numpy as np
from bench_ros_loop import run

from common import fo_smc_cmd, save


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--duration", type=float, default=20.0)
    ap.add_argument("--repeats", type=int, default=3)
    a = ap.parse_args()
    ctrl = fo_smc_cmd()
    runs = {"off": [], "on": []}
    for i in range(a.repeats):
        for key, over in (
            ("off", ["-p", "beam_rate_hz:=0.0"]),
            ("on", ["-p", "beam_rate_hz:=30.0"]),
        ):
            st = run(f"markers {key} #{i + 1}", ctrl, a.duration, over)
            runs[key].append(st["late_fraction"])
    off, on = np.array(runs["off"]), np.array(runs["on"])
    verdict = bool(on.mean() <= off.max() + 1e-12 or on.mean() - off.mean() <= off.std(ddof=1))
    print(
        f"late fraction off {100 * off.mean():.2f} % (runs {np.round(100 * off, 2).tolist()}), "
        f"on {100 * on.mean():.2f} % (runs {np.round(100 * on, 2).tolist()}); "
        f"within the spread of off: {verdict}"
    )
    save(
        "beam",
        {
            "duration_s": a.duration,
            "late_fraction_off": off.tolist(),
            "late_fraction_on": on.tolist(),
            "within_spread_of_off": verdict,
        },
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
