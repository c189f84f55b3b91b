"""plant_sim's run statistics, in this process (no other node): a run without an end."""

from __future__ import annotations

import pytest

rclpy = pytest.importorskip("rclpy")

from rclpy.parameter import Parameter  # noqa: E402
from std_msgs.msg import Float64MultiArray  # noqa: E402

from rosutil import new_domain_id  # noqa: E402


def test_a_run_without_an_end_keeps_its_timing_over_its_last_ticks(monkeypatch):
    """Issue 36: with no duration the statistics silently described only the first 600 000
    ticks. They now describe the last TIMING_TICKS (here 100 of 251) and say so; the counts
    cover the whole run; a trajectory asked for grows with it."""
    from flexlink_sim import node as sim

    monkeypatch.setattr(sim, "TIMING_TICKS", 100)
    ctx = rclpy.Context()
    rclpy.init(context=ctx, domain_id=new_domain_id())
    try:
        n = sim.PlantSimNode(
            context=ctx,
            parameter_overrides=[
                Parameter("duration", value=0.0),
                Parameter("timing", value="lockstep"),
            ],
        )
        cmd = Float64MultiArray(data=[0.01])
        for _ in range(250):
            n.publish_measurement()
            n._on_command(cmd)
            n.advance()
        n.publish_measurement()
        st = n.stats()
        assert st["measurements"] == 251 and st["commands"] == 250
        assert st["timing_ticks"] == 100
        arr = n.latency_arrays()
        pt = arr["publish_time"]
        assert pt.size == 100 and (pt[1:] > pt[:-1]).all()  # the last 100, oldest first
        assert arr["latency"][-1] != arr["latency"][-1]  # the newest is not answered yet (NaN)
        n.destroy_node()
    finally:
        rclpy.shutdown(context=ctx)
