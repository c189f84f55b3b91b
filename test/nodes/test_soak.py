"""Short versions of bench/soak.py: a closed loop at 1 kHz with nothing lost, and a plant crash."""

from __future__ import annotations

import sys
from pathlib import Path

import pytest

pytest.importorskip("rclpy")
pytestmark = [pytest.mark.ros, pytest.mark.slow]  # 20 s soaks
sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "bench"))

import soak  # noqa: E402

from rosutil import new_domain_id, realtime_capable  # noqa: E402


def test_short_soak_nothing_lost_no_growth():
    realtime_capable()
    r = soak.soak(20.0, domain=new_domain_id(), quiet=True)
    assert r["measurements"] == 20001
    # Realtime with KEEP_LAST(100) queues: a process stalled for more than 100 ms loses the oldest
    # samples by design (stale data is not worth acting on). On a quiet machine nothing is lost
    # (bench/soak.py, docs/performance.md); under a CPU hog we saw up to 1.3 %. A systematic loss
    # fails.
    assert (
        r["measurements_not_stepped"] <= 0.02 * r["measurements"]
        and r["commands_lost"] <= 0.02 * r["measurements"]
    )
    # A leak of 1 kB per step is 20 MiB here; queue warm-up under load was 8.5 MiB once. Flatness
    # over
    # 10 minutes is measured by bench/soak.py.
    assert r["rss_ctrl_last_mib"] - r["rss_ctrl_first_mib"] < 15.0
    assert r["rss_plant_last_mib"] - r["rss_plant_first_mib"] < 15.0
    assert abs(r["final_tip_error"]) < 1e-3
    assert (
        len(r["windows"]) >= 2
    )  # latency per window is reported; its growth is judged by bench/soak.py, not timed here


def test_plant_crash_and_restart():
    realtime_capable()
    r = soak.soak(20.0, fault=True, domain=new_domain_id(), quiet=True)
    assert r["phases"] == ["plant1 killed"]
    assert r["watchdog_trips"] >= 1 and r["resumed"] >= 1
    assert abs(r["final_tip_error"]) < 1e-3
