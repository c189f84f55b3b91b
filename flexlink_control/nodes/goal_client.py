"""The goal client of ``flexlink goal``: send goals to a running fo_smc and judge each move from
the measurements.

fo_smc in planned mode without a plan file (``config/fo_smc_planned.yaml``, or a user's arm's
generated config) plans a minimum-time move to every goal on ``~/goal`` (std_msgs/Float64).
This sends the goals one after the other, each once the move before it has ended, and judges
each move as a real driver sees it: from the measured tip on ``/joint_states`` (the joint
``tip_joint``) against the reference fo_smc publishes on ``~/signals``
(:func:`flexlink_control.sim.moves.judge_move`). A move has ended when the reference has reached
the goal and the measured tip has stayed within ``tolerance`` of it for ``hold`` seconds; its
settling time is counted from the move's start (the reference leaving the goal before it) to the
last sample outside the tolerance. A stop on ``/diagnostics`` (level ERROR) or no settling within
``timeout`` ends the sequence.
"""

from __future__ import annotations

import time
from dataclasses import asdict, dataclass

from flexlink_control.sim.moves import judge_move

__all__ = ["MoveResult", "send_goals"]


@dataclass
class MoveResult:
    """One goal's move, judged from the measured tip."""

    goal: float
    start: float  # the tip angle the move started from (the reference's) [rad]
    sent_at: float  # stamps [s] (the driver's clock)
    started_at: float | None = None  # the reference leaves the start
    reference_done_at: float | None = None  # the reference at the goal
    settled_at: float | None = None  # the last measured sample outside the tolerance
    settling_s: float | None = None  # settled_at - started_at
    planned_s: float | None = None  # reference_done_at - started_at
    overshoot_rad: float = 0.0  # beyond the goal, in the move's direction
    final_error_rad: float | None = None
    error: str = ""

    def words(self, tolerance: float) -> str:
        """One line: the move, how long it took to settle, its plan's length, the overshoot.

        Parameters
        ----------
        tolerance : float
            The band the settling was judged in [rad].
        """
        if self.error:
            return f"goal {self.goal:.6g} rad: {self.error}"
        return (
            f"goal {self.goal:.6g} rad (from {self.start:.6g}): within {1e3 * tolerance:g} mrad "
            f"{self.settling_s:.3f} s after the move started (the plan: {self.planned_s:.3f} s); "
            f"overshoot {1e3 * self.overshoot_rad:.2f} mrad, final error "
            f"{1e3 * self.final_error_rad:+.3f} mrad (measured tip)"
        )

    def as_dict(self) -> dict:
        """The fields, for JSON."""
        return asdict(self)


class _GoalClient:
    """The ROS side: the goal publisher and the measured tip, the reference and the stops."""

    def __init__(self, node: str, tip_joint: str) -> None:
        import rclpy
        from diagnostic_msgs.msg import DiagnosticArray
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.qos import QoSProfile, ReliabilityPolicy
        from sensor_msgs.msg import JointState
        from std_msgs.msg import Float64, Float64MultiArray

        self.Float64 = Float64
        self.name, self.tip_joint = node, tip_joint
        rclpy.init()
        self.n = rclpy.create_node("flexlink_goal")
        self.ex = SingleThreadedExecutor()
        self.ex.add_node(self.n)
        qos = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)
        self.tips: dict[int, float] = {}  # the measured tip by stamp, since the goal was sent
        self.refs: list[tuple[int, float]] = []  # (stamp, reference) since then
        self.last_ref: tuple[int, float] | None = None
        self.stops: list[str] = []
        self.sent: int | None = None  # the stamp the current goal was sent at
        self.n.create_subscription(JointState, "/joint_states", self._on_js, qos)
        self.n.create_subscription(Float64MultiArray, f"/{node}/signals", self._on_sig, qos)
        self.n.create_subscription(DiagnosticArray, "/diagnostics", self._on_diag, 10)
        self.pub = self.n.create_publisher(Float64, f"/{node}/goal", 10)

    def _on_js(self, m) -> None:
        names = list(m.name)
        if self.tip_joint in names and self.sent is not None:
            k = m.header.stamp.sec * 1_000_000_000 + m.header.stamp.nanosec
            if k > self.sent:
                self.tips[k] = m.position[names.index(self.tip_joint)]

    def _on_sig(self, m) -> None:
        from flexlink_control.core.telemetry import unpack

        for row in unpack(m):
            st = row.header.stamp
            k = st.sec * 1_000_000_000 + st.nanosec
            self.last_ref = (k, float(row.position[list(row.name).index("theta_d")]))
            if self.sent is not None and k > self.sent:
                self.refs.append(self.last_ref)

    def _on_diag(self, m) -> None:
        for st in m.status:
            if st.level == 2 and self.name in st.name:  # DiagnosticStatus.ERROR
                self.stops.append(st.message)

    def wait_ready(self, timeout: float = 10.0) -> None:
        t_end = time.monotonic() + timeout
        while self.pub.get_subscription_count() == 0 or self.last_ref is None:
            if time.monotonic() > t_end:
                break
            self.ex.spin_once(timeout_sec=0.05)
        node = self.name
        if self.pub.get_subscription_count() == 0:
            raise RuntimeError(
                f"no {node} listens on /{node}/goal (is it running, in planned mode without a "
                "plan file?)"
            )
        if self.last_ref is None:
            raise RuntimeError(f"nothing on /{node}/signals: is {node} running and active?")

    def move(self, g: float, tolerance: float, hold: float, timeout: float) -> MoveResult:
        """Send the goal ``g``, follow its move until it has ended (or a stop, or ``timeout``)."""
        self.sent, start = self.last_ref
        self.tips.clear()
        self.refs.clear()
        res = MoveResult(goal=float(g), start=start, sent_at=self.sent * 1e-9)
        self.pub.publish(self.Float64(data=float(g)))
        t_stop = time.monotonic() + timeout
        while True:
            t_judge = time.monotonic() + 0.2
            while time.monotonic() < t_judge and not self.stops:
                self.ex.spin_once(timeout_sec=0.05)
            since = [(k, r) for k, r in self.refs if k in self.tips]
            y = [self.tips[k] for k, _ in since]
            j = judge_move(
                [k * 1e-9 for k, _ in since], y, [r for _, r in since], g, start, tolerance, hold
            )
            if j["settled_at"] is not None:
                res.started_at, res.reference_done_at = j["started_at"], j["reference_done_at"]
                res.settled_at, res.overshoot_rad = j["settled_at"], j["overshoot_rad"]
                res.settling_s = res.settled_at - res.started_at
                res.planned_s = res.reference_done_at - res.started_at
                res.final_error_rad = y[-1] - g
                return res
            if self.stops:
                res.error = f"{self.name} stopped: {self.stops[-1]}"
                return res
            if time.monotonic() > t_stop:
                res.error = f"did not settle within {1e3 * tolerance:g} mrad in {timeout:g} s" + (
                    "" if j["started_at"] else " (the move never started)"
                )
                return res

    def close(self) -> None:
        import rclpy

        self.n.destroy_node()
        rclpy.try_shutdown()


def send_goals(
    goals,
    *,
    node: str = "fo_smc",
    tip_joint: str = "tip",
    tolerance: float = 1e-3,
    hold: float = 0.5,
    timeout: float = 30.0,
    say=print,
) -> list[MoveResult]:
    """Send ``goals`` to ``/<node>/goal`` one after the other and judge each move.

    Parameters
    ----------
    goals : sequence of float
        Target tip angles [rad].
    node : str
        fo_smc's node name (its ``~/goal`` and ``~/signals``).
    tip_joint : str
        The tip's joint in ``/joint_states``.
    tolerance, hold : float
        A move has ended when the measured tip stays within ``tolerance`` [rad] of the goal for
        ``hold`` [s] after the reference reached it.
    timeout : float
        At most this long for each move [s] (from the goal's sending).
    say : callable
        Prints a line of progress.
    """
    c = _GoalClient(node, tip_joint)
    results: list[MoveResult] = []
    try:
        c.wait_ready()
        for g in goals:
            say(f"goal {g:.6g} rad: sent (the reference at {c.last_ref[1]:.6g} rad)")
            res = c.move(g, tolerance, hold, timeout)
            results.append(res)
            say(res.words(tolerance))
            if res.error:
                break
    finally:
        c.close()
    return results
