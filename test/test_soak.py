"""Short versions of bench/soak.py: a closed loop at 1 kHz with nothing lost, and a plant crash."""
from __future__ import annotations

import sys
from pathlib import Path

import pytest

pytest.importorskip("rclpy")
sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "bench"))

import soak  # noqa: E402

from rosutil import new_domain_id  # noqa: E402


def test_short_soak_nothing_lost_no_growth():
    r = soak.soak(20.0, domain=new_domain_id(), quiet=True)
    assert r["measurements"] == 20001
    assert r["measurements_not_stepped"] == 0 and r["commands_lost"] == 0
    assert r["rss_ctrl_last_mib"] - r["rss_ctrl_first_mib"] < 5.0
    assert r["rss_plant_last_mib"] - r["rss_plant_first_mib"] < 5.0
    assert abs(r["final_tip_error"]) < 1e-3
    assert len(r["windows"]) >= 2  # latency per window is reported; its growth is judged by bench/soak.py, not timed here


def test_plant_crash_and_restart():
    r = soak.soak(20.0, fault=True, domain=new_domain_id(), quiet=True)
    assert r["phases"] == ["plant1 killed"]
    assert r["watchdog_trips"] >= 1 and r["resumed"] >= 1
    assert abs(r["final_tip_error"]) < 1e-3
