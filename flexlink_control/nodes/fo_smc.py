"""fo_smc: the FO-SMC controller node.

Subscribes ``/joint_states`` (sensor_msgs/JointState), runs one observer and
SMC update per measurement and publishes the torque on
``/effort_controller/commands`` (std_msgs/Float64MultiArray, the
ros2_control JointGroupEffortController convention).  Publishes
``~/signals`` (sensor_msgs/JointState, stamped with the measurement time;
names sigma, g_hat_0, g_hat_1, u, u_applied, theta_d, dtheta_d, ddtheta_d in
``position``).  With ``reference.mode: topic`` it takes the reference from
``~/reference`` (std_msgs/Float64MultiArray [theta_d, dtheta_d, ddtheta_d]).

The design is built and verified when the node starts; an invalid design
stops it with one fatal message and exit status 1.
"""
from __future__ import annotations

import math
import sys

import rclpy
from rclpy.node import Node
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

from flexlink_control.assembly import build_controller, build_design, build_reference
from flexlink_control.errors import FlexlinkError
from flexlink_control.params import FO_SMC_PARAMS, ParamSpec

from .common import LOOP_QOS, TELEMETRY_QOS, declare_schema, make_executor, fatal, run_main, spin_node

__all__ = ["FoSmcNode", "main", "SIGNAL_NAMES"]

SIGNAL_NAMES = ["sigma", "g_hat_0", "g_hat_1", "u", "u_applied", "theta_d", "dtheta_d", "ddtheta_d"]

NODE_PARAMS = [
    ParamSpec("executor", "events", "'events' (rclpy.experimental.EventsExecutor) or 'single' (SingleThreadedExecutor)", "", True),
    ParamSpec("publish_signals", True, "Publish ~/signals for recording and plotting", "", True),
]


class FoSmcNode(Node):
    def __init__(self, **kwargs) -> None:
        super().__init__("fo_smc", **kwargs)
        self.params = declare_schema(self, FO_SMC_PARAMS + NODE_PARAMS)
        design_params = {k: v for k, v in self.params.items() if k not in {s.name for s in NODE_PARAMS}}
        # Empty observer matrices mean "compute them".
        for k in ("observer.G", "observer.D", "observer.H", "observer.T"):
            if design_params.get(k) is None:
                design_params[k] = []
        self.design = build_design(design_params)
        self.controller = build_controller(self.design, design_params)
        self.reference = build_reference(design_params)
        self.ref_from_topic = self.params["reference.mode"] == "topic"
        self.hub = self.params["joints.hub"]
        self.tip = self.params["joints.tip"]
        cmd_joints = list(self.params["joints.command"])
        if self.hub not in cmd_joints:
            raise FlexlinkError(f"joints.command {cmd_joints} must contain the hub joint {self.hub!r}")
        self._cmd_index = cmd_joints.index(self.hub)
        self._cmd_data = [0.0] * len(cmd_joints)
        self._cmd = Float64MultiArray()
        self._sig = JointState()
        self._sig.name = list(SIGNAL_NAMES)
        self._pub_signals = self.params["publish_signals"]
        self._names_cache: list[str] | None = None
        self._idx = (0, 1)
        self._t0_ns: int | None = None
        self._last_ns: int | None = None
        self._ref = (self.reference.target, 0.0, 0.0)
        self.count = 0
        self.rejected = 0

        self.cmd_pub = self.create_publisher(Float64MultiArray, "/effort_controller/commands", LOOP_QOS)
        self.sig_pub = self.create_publisher(JointState, "~/signals", TELEMETRY_QOS)
        self.create_subscription(JointState, "/joint_states", self._on_measurement, LOOP_QOS)
        if self.ref_from_topic:
            self.create_subscription(Float64MultiArray, "~/reference", self._on_reference, 10)
        d = self.design
        self.get_logger().info(
            f"design verified: observer order {d.observer.order}, design model {d.design_model.nmodes} modes, "
            f"closed-loop spectral radius {d.rho_design:.5f} (design) / "
            + (f"{d.rho_truth:.5f} ({d.truth_modes}-mode truth)" if d.rho_truth else "not checked (truth)")
            + f"; u_max {self.controller.u_max} N m; reference {self.params['reference.mode']}"
        )

    def _on_reference(self, msg: Float64MultiArray) -> None:
        v = list(msg.data) + [0.0, 0.0, 0.0]
        if all(math.isfinite(x) for x in v[:3]):
            self._ref = (v[0], v[1], v[2])

    def _indices(self, names) -> tuple[int, int] | None:
        if names is not self._names_cache and names != self._names_cache:
            try:
                self._idx = (names.index(self.hub), names.index(self.tip))
            except ValueError:
                return None
            self._names_cache = list(names)
        return self._idx

    def _on_measurement(self, msg: JointState) -> None:
        idx = self._indices(msg.name)
        pos = msg.position
        if idx is None or len(pos) <= max(idx):
            self.rejected += 1
            return
        yc, yt = pos[idx[0]], pos[idx[1]]
        if not (math.isfinite(yc) and math.isfinite(yt)):
            self.rejected += 1
            return
        st = msg.header.stamp
        ns = st.sec * 1_000_000_000 + st.nanosec
        if self._last_ns is not None:
            if ns == self._last_ns:
                # A repeated measurement (lockstep resend): answer again, do not step.
                self.cmd_pub.publish(self._cmd)
                return
            if ns < self._last_ns:
                self.rejected += 1
                return
        if self._t0_ns is None:
            self._t0_ns = ns
        self._last_ns = ns
        if self.ref_from_topic:
            rd, rv, ra = self._ref
        else:
            rd, rv, ra = self.reference((ns - self._t0_ns) * 1e-9)
        r = self.controller.step(yc, yt, rd, rv, ra)
        data = self._cmd_data
        data[self._cmd_index] = r.u_applied
        self._cmd.data = data
        self.cmd_pub.publish(self._cmd)
        self.count += 1
        if self._pub_signals:
            s = self._sig
            s.header.stamp = st
            s.position = [r.sigma, r.g0, r.g1, r.u, r.u_applied, rd, rv, ra]
            self.sig_pub.publish(s)


def main(args=None) -> int:
    def run() -> int:
        try:
            node = FoSmcNode()
        except FlexlinkError as exc:
            return fatal("fo_smc", f"refusing to start: {exc}")
        try:
            ex = make_executor(node.params["executor"])
        except FlexlinkError as exc:
            return fatal("fo_smc", str(exc))
        try:
            spin_node(node, ex)
        finally:
            node.get_logger().info(f"stopping after {node.count} control steps, {node.rejected} measurements rejected")
            node.destroy_node()
        return 0

    return run_main(run, args)


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
