#!/usr/bin/env python3
"""fo_smc with its guarded law replaced by a stub of no cost (bench only): the node's
measurement path, source lock, hold, loop watch, publish and timers as shipped, and in place of
``SafeLoop.on_measurement`` (the observer, the law, the consistency monitor and its checks) a
Python float expression that commands 0 N m. Its CPU per sample is the most a compiled law and
guards could take off fo_smc's (bench_loop_floor.py's row "fo_smc, law stubbed").

Run as fo_smc is: ``python bench/fo_smc_stub_law.py --ros-args --params-file ...``.
"""

from __future__ import annotations

import sys

from flexlink_control.core.guards.safety import SafeLoop
from flexlink_control.core.laws.controller import StepResult
from flexlink_control.nodes import fo_smc


def _stub(self, now, stamp_ns, yc, yt, ref, effort=None, timing=None):
    """The guarded law's bookkeeping the node reads (the watchdog's time, the last stamp and
    command), and a command of 0 N m: what a compiled law's call would leave in Python."""
    self.last_stamp = stamp_ns
    self.last_y = (yc, yt)
    self.last_valid_time = now
    u = 0.0 * (yt - ref[0])
    self.last_command = u
    self.last_result = _RESULT
    return u, True


_RESULT = StepResult(0.0, 0.0, 0.0, 0.0, 0.0)  # (the node's telemetry reads it)


SafeLoop.on_measurement = _stub
SafeLoop.feed_monitor = lambda self: None

if __name__ == "__main__":
    sys.exit(fo_smc.main())
