"""plant_sim's ``~/beam``: the deflected link, its tip and the reference tip as markers.

A visualization_msgs/MarkerArray in ``frame_id``: the link as a LINE_STRIP of ``beam_points``
points (:mod:`flexlink_control.core.model.beam`: the model's mode shapes, or for the table source a
cubic that ends at the model's tip deflection), a sphere at the tip, and a sphere at the
reference tip (the last ``theta_d`` on ``beam_reference_topic``). Built after the measurement is
out, off its path.
"""

from __future__ import annotations

import math
import threading

from geometry_msgs.msg import Point
from std_msgs.msg import Float64MultiArray
from visualization_msgs.msg import Marker, MarkerArray

from flexlink_control.core.errors import FlexlinkError
from flexlink_control.core.model.beam import BeamShape
from flexlink_control.core.telemetry import unpack
from flexlink_control.nodes.common import publish
from flexlink_control.nodes.waitloop import Taker

__all__ = ["BeamMarkers"]


def _marker(frame: str, ns: str, kind: int, rgba, size: float) -> Marker:
    m = Marker()
    m.header.frame_id = frame
    m.ns, m.id, m.type, m.action = ns, 0, kind, Marker.ADD
    m.pose.orientation.w = 1.0
    m.scale.x = m.scale.y = m.scale.z = size
    m.color.r, m.color.g, m.color.b, m.color.a = rgba
    return m


class BeamMarkers:
    """The markers of the link and their publisher, on ``node``'s ``~/beam``.

    Parameters
    ----------
    node : Node
        The plant_sim node (its publisher, its context).
    modal : ModalData
        The plant's modes (the link's shapes).
    points : int
        Points along the link's LINE_STRIP.
    frame : str
        The markers' frame.
    reference_topic : str
        A controller's ``~/signals`` whose ``theta_d`` is drawn as the reference tip ('' for
        none).
    """

    def __init__(self, node, modal, *, points: int, frame: str, reference_topic: str) -> None:
        self._node = node
        self.shape = BeamShape(modal, points)
        self.pub = node.create_publisher(MarkerArray, "~/beam", 10)
        self.published = 0
        self._strip = _marker(frame, "link", Marker.LINE_STRIP, (0.12, 0.47, 0.71, 1.0), 0.01)
        self._strip.points = [Point() for _ in self.shape.s]
        self._tip = _marker(frame, "tip", Marker.SPHERE, (1.0, 0.5, 0.05, 1.0), 0.04)
        self._ref = _marker(frame, "reference_tip", Marker.SPHERE, (0.17, 0.63, 0.17, 0.6), 0.05)
        self._theta_d: float | None = None
        self._theta_d_index: int | None = None
        self._ref_sub = None
        self._ref_topic = reference_topic
        self._ref_lock = threading.Lock()  # the executor's thread subscribes, the loop's takes
        if reference_topic:
            try:
                node.resolve_topic_name(reference_topic)
            except Exception as exc:  # noqa: BLE001 - rclpy's name exceptions have no common base
                raise FlexlinkError(
                    f"parameter beam_reference_topic = {reference_topic!r} is not a valid topic "
                    f"name ({type(exc).__name__})"
                ) from None

    def watch(self) -> None:
        """Subscribe to the reference topic while someone subscribes to ``~/beam``, and not
        otherwise: a subscriber there makes the controller publish its telemetry every sample
        (fo_smc's ``~/signals``: about 10 us a sample of its loop, for a marker nobody draws).
        Called from the node's executor thread (its timer, its wait for peers).
        """
        want = bool(self._ref_topic) and self.pub.get_subscription_count() > 0
        if want and self._ref_sub is None:
            # taken when a beam is drawn (30 Hz), not at every sample
            self._ref_sub = Taker(self._node, Float64MultiArray, self._ref_topic, 1)
        elif not want and self._ref_sub is not None:
            with self._ref_lock:
                sub, self._ref_sub = self._ref_sub, None
                self._theta_d = None
            sub.destroy()

    def _take_reference(self) -> None:
        with self._ref_lock:
            sub = self._ref_sub
            got = sub.take_now() if sub is not None else []
        if got:
            self._on_reference_signal(got[-1][0])

    def _on_reference_signal(self, batch) -> None:
        """theta_d of the newest sample of a controller's signals batch (core.telemetry)."""
        try:
            rows = unpack(batch)
        except ValueError:
            return
        if not rows:
            return
        msg = rows[-1]
        if self._theta_d_index is None:
            if "theta_d" not in msg.name:
                return
            self._theta_d_index = list(msg.name).index("theta_d")
        self._theta_d = float(msg.position[self._theta_d_index])

    def publish(self, stamp, tr) -> None:
        """The link, its tip and the reference tip at the state just measured.

        Parameters
        ----------
        stamp : Time
            The measurement's stamp.
        tr : GroundTruth
            The plant's true configuration.
        """
        x, y = self.shape.xy(tr.theta, tr.p)
        for pt, xi, yi in zip(self._strip.points, x.tolist(), y.tolist(), strict=True):
            pt.x, pt.y = xi, yi
        self._tip.pose.position.x, self._tip.pose.position.y = float(x[-1]), float(y[-1])
        markers = [self._strip, self._tip]
        if self._theta_d is not None:
            L = self.shape.length
            self._ref.pose.position.x = L * math.cos(self._theta_d)
            self._ref.pose.position.y = L * math.sin(self._theta_d)
            markers.append(self._ref)
        self._take_reference()
        for m in markers:
            m.header.stamp = stamp
        publish(self.pub, MarkerArray(markers=markers), self._node.context)
        self.published += 1
