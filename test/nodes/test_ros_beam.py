"""plant_sim's ~/beam (visualization_msgs/MarkerArray) against its own ground truth, both model
sources, in lockstep (deterministic)."""

from __future__ import annotations

import math

import numpy as np
import pytest

rclpy = pytest.importorskip("rclpy")

from sensor_msgs.msg import JointState  # noqa: E402
from std_msgs.msg import Float64MultiArray  # noqa: E402
from visualization_msgs.msg import Marker, MarkerArray  # noqa: E402

from rosutil import CONFIG, Probe, Proc, new_domain_id, node_cmd, processes, ros_env  # noqa: E402

PLANT = "flexlink_sim.node"
CTRL = "flexlink_control.nodes.fo_smc"


def _stamp(m) -> int:
    return m.header.stamp.sec * 1_000_000_000 + m.header.stamp.nanosec


@pytest.mark.parametrize("source", ["table", "physics"])
def test_beam_markers_match_the_ground_truth(tmp_path, source):
    dom = new_domain_id()
    duration, rate, points = 1.0, 100.0, 25
    probe = Probe(
        dom,
        {
            "beam": (MarkerArray, "/plant_sim/beam"),
            "gt": (Float64MultiArray, "/plant_sim/ground_truth"),
            "js": (JointState, "/joint_states"),  # so that min_subscribers 2 waits for the probe
        },
    )
    plant_over = {
        "timing": "lockstep",
        "duration": duration,
        "min_subscribers": 2,  # fo_smc and the probe: a probe discovered late missed beams
        "beam_rate_hz": rate,
        "beam_points": points,
        "frame_id": "arm_base",
        "model.source": source,
    }
    try:
        with processes(
            ("ctrl", node_cmd(CTRL, CONFIG / "fo_smc.yaml", overrides={"use_sim_time": "true"})),
            domain_id=dom,
            tmp=tmp_path,
        ) as procs:
            assert probe.spin_until(lambda: probe.node.count_publishers("/fo_smc/signals") > 0, 60)
            procs["plant"] = Proc(
                node_cmd(PLANT, CONFIG / "plant_sim.yaml", overrides=plant_over),
                ros_env(dom),
                tmp_path / "plant.log",
            )
            n_beam = int(duration * rate) + 1
            ok = probe.spin_until(
                lambda: (
                    len(probe.msgs["beam"]) >= n_beam
                    and len(probe.msgs["gt"]) >= int(duration * 1000) + 1
                ),
                120,
            )
            assert procs["plant"].wait(60) == 0, procs["plant"].output()
            probe.spin_until(lambda: False, 0.3)
            assert ok, (len(probe.msgs["beam"]), len(probe.msgs["gt"]), procs["plant"].output())
    finally:
        probe.close()
    beams, gts = probe.msgs["beam"], {_stamp(m): m for m in probe.msgs["gt"]}
    # the rate: one MarkerArray every 1 / beam_rate_hz of simulated time
    assert len(beams) == n_beam
    stamps = np.array([_stamp(b.markers[0]) for b in beams]) * 1e-9
    np.testing.assert_allclose(np.diff(stamps), 1.0 / rate, atol=1e-9)
    with_ref = 0
    for b in beams:
        strip, tip = b.markers[0], b.markers[1]
        assert strip.type == Marker.LINE_STRIP and tip.type == Marker.SPHERE
        assert strip.header.frame_id == "arm_base" and len(strip.points) == points
        g = gts[_stamp(strip)]
        th, wl = g.position[g.name.index("theta")], g.position[g.name.index("tip_deflection")]
        p0, pl = strip.points[0], strip.points[-1]
        assert (p0.x, p0.y) == (0.0, 0.0)  # the hub
        L = 1.0
        assert pl.x == pytest.approx(L * math.cos(th) - wl * math.sin(th), abs=1e-9)
        assert pl.y == pytest.approx(L * math.sin(th) + wl * math.cos(th), abs=1e-9)
        assert (tip.pose.position.x, tip.pose.position.y) == (pl.x, pl.y)
        if len(b.markers) == 3:  # the reference tip, once the controller's signals arrived
            ref = b.markers[2].pose.position
            assert math.hypot(ref.x, ref.y) == pytest.approx(L, abs=1e-12)
            assert math.atan2(ref.y, ref.x) == pytest.approx(math.pi / 4, abs=1e-12)
            with_ref += 1
    assert with_ref >= n_beam - 5


def test_the_reference_is_subscribed_only_while_the_beam_is_viewed():
    # a subscriber on the controller's ~/signals makes it publish its telemetry every sample
    # (about 10 us of fo_smc's loop a sample): plant_sim holds one only while ~/beam is viewed
    import time

    import rclpy

    from flexlink_control.core.parameters.config import PlantConfig
    from flexlink_control.sim.loader import plant_params
    from flexlink_sim.beam_markers import BeamMarkers

    ctx = rclpy.Context()
    rclpy.init(context=ctx, domain_id=new_domain_id())
    node = rclpy.create_node("beam_probe", context=ctx)
    viewer = rclpy.create_node("beam_viewer", context=ctx)
    try:
        md = PlantConfig.coerce(plant_params()).model.modal(5)
        beam = BeamMarkers(node, md, points=5, frame="f", reference_topic="/fo_smc/signals")

        def subscribers_after_watch(want: int) -> int:
            deadline = time.monotonic() + 10.0
            while time.monotonic() < deadline:
                beam.watch()
                n = node.count_subscribers("/fo_smc/signals")
                if n == want:
                    break
                time.sleep(0.05)
            return n

        assert subscribers_after_watch(0) == 0  # nobody views ~/beam
        sub = viewer.create_subscription(MarkerArray, "/beam_probe/beam", lambda m: None, 10)
        assert subscribers_after_watch(1) == 1
        viewer.destroy_subscription(sub)
        assert subscribers_after_watch(0) == 0
        beam._take_reference()  # (after the unsubscription: nothing to take, no error)
    finally:
        viewer.destroy_node()
        node.destroy_node()
        rclpy.shutdown(context=ctx)
